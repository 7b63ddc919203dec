"""Reading one file once: size, sha256, image header and trailer (decoding with ``deep``), and
for a per-sample JSON its schema and consistency.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2

from bearing_data.io.codecs import decode_image, sha256_hex
from bearing_data.validation.documents import _loads
from bearing_data.validation.samples import _MATCH, _sample_issues

__all__: list[str] = []  # helpers of check_dataset, no public names

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"
_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_IMAGE_EXT = frozenset({"jpg", "jpeg", "png", "tif", "tiff"})

_Raw = tuple[str, str, str, str]  # check, location, found, expected


@dataclass(frozen=True)
class _FilePlan:
    """One file to read: its manifest entry (size, sha256), the image size it must decode to,
    and, for a per-sample JSON, the metadata.csv row that refers to it."""

    rel: str
    entry: tuple[int, str] | None = None
    shape: tuple[int, int] | None = None
    sample_row: int | None = None


@dataclass
class _FileResult:
    """What reading one file found; ``values`` are a valid sample JSON's :data:`_MATCH` fields."""

    size: int = 0
    raws: list[_Raw] = field(default_factory=list)
    values: tuple[Any, ...] | None = None


def _format_problem(ext: str, data: bytes) -> tuple[str, str] | None:
    """(found, expected) when an image's header or trailer bytes are wrong, else None."""
    if ext in ("jpg", "jpeg"):
        if data[:3] != b"\xff\xd8\xff" or data[-2:] != b"\xff\xd9":
            got = f"starts {data[:3].hex(' ') or '(empty)'}, ends {data[-2:].hex(' ')}"
            return got, "JPEG: starts ff d8 ff (SOI), ends ff d9 (EOI)"
    elif ext == "png":
        if data[:8] != _PNG_SIGNATURE or data[-12:] != _PNG_IEND:
            return f"starts {data[:8].hex(' ')}, ends {data[-12:].hex(' ')}", "PNG signature, IEND"
    elif ext in ("tif", "tiff") and data[:4] not in _TIFF_MAGIC:
        return f"starts {data[:4].hex(' ')}", "a TIFF header (II*\\0 or MM\\0*)"
    return None


def _decoded_shape(ext: str, data: bytes) -> tuple[int, int] | None:
    """(height, width) of a decoded image, or None when it does not decode."""
    if ext not in ("tif", "tiff"):
        image = decode_image(data, cv2.IMREAD_UNCHANGED)
        return None if image is None else (int(image.shape[0]), int(image.shape[1]))
    import warnings

    from rasterio.errors import NotGeoreferencedWarning, RasterioError
    from rasterio.io import MemoryFile

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with MemoryFile(data) as mem, mem.open() as ds:
                arr = ds.read()
    except (RasterioError, ValueError):
        return None
    return int(arr.shape[1]), int(arr.shape[2])


def _inspect(root: Path, plan: _FilePlan, deep: bool) -> _FileResult:
    """Read one file once: size, sha256, image header/trailer (decode with ``deep``), and for a
    per-sample JSON its schema and consistency, keeping the fields to match with its row."""
    rel = plan.rel
    try:
        data = (root / rel).read_bytes()
    except OSError as exc:
        why = f"unreadable ({exc.strerror or exc})"
        return _FileResult(raws=[("files.exist", rel, why, "a readable file")])
    res = _FileResult(size=len(data))
    if plan.entry is not None:
        size, sha = plan.entry
        if len(data) != size:
            res.raws.append(("files.size", rel, f"{len(data)} bytes", f"{size} bytes (manifest)"))
        digest = sha256_hex(data)
        if digest != sha:
            res.raws.append(("manifest.checksum", rel, f"sha256 {digest}", f"{sha} (manifest)"))
    ext = rel.rsplit(".", 1)[-1].lower()
    if ext in _IMAGE_EXT:
        if (problem := _format_problem(ext, data)) is not None:
            res.raws.append(("files.format", rel, *problem))
        if deep and (shape := _decoded_shape(ext, data)) != plan.shape:
            want = f"{plan.shape[1]}x{plan.shape[0]} px" if plan.shape else f"a {ext} image"
            got = "does not decode" if shape is None else f"decodes to {shape[1]}x{shape[0]} px"
            if shape is None or plan.shape is not None:
                res.raws.append(("files.decode", rel, got, want))
    if plan.sample_row is not None:
        try:
            doc, finite = _loads(data)
        except ValueError as exc:
            res.raws.append(("schema.sample", rel, f"not valid JSON ({exc})", "a JSON document"))
            return res
        issues = _sample_issues(rel, doc, finite=finite)
        res.raws += [(i.check, rel, i.found, i.expected) for i in issues]
        if not any(i.check == "schema.sample" for i in issues):
            res.values = tuple(get(doc) for _, _, get in _MATCH)
    return res
