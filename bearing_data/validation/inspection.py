"""Reading one file once: size, sha256, image header and trailer (decoding with ``deep``), and
for a per-sample JSON its schema and consistency; and the work unit that reads a folder's
files (one block's patches and JSONs) on a worker.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import cv2

from bearing_data.io.codecs import decode_image, read_bytes, sha256_hex
from bearing_data.validation.documents import _loads
from bearing_data.validation.samples import _MATCH, _sample_issues

__all__: list[str] = []  # helpers of check_dataset, no public names

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"
_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_IMAGE_EXT = frozenset({"jpg", "jpeg", "png", "tif", "tiff"})
#: JPEG start-of-frame markers (SOF0..SOF15 but DHT, JPG and DAC), which carry the size.
_JPEG_SOF = frozenset(
    {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
)
#: An eighth-scale grey decode: every entropy-coded byte of every component is still decoded
#: (that is where damage shows), but the inverse DCT shrinks 64-fold and the chroma's, the
#: upsampling and the colour conversion are left out.
_REDUCED = cv2.IMREAD_REDUCED_GRAYSCALE_8 | cv2.IMREAD_IGNORE_ORIENTATION

_Raw = tuple[str, str, str, str]  # check, location, found, expected


class _FilePlan(NamedTuple):
    """One file to read: its manifest entry (size, sha256), the image size it must decode to,
    and, for a per-sample JSON, the metadata.csv row that refers to it (a tuple: 181,000 of
    them are made and sent to workers per 90k dataset)."""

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


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(height, width) from the first start-of-frame before the first scan, or None when the
    markers up to it are not plain (the full decoder then has the last word)."""
    if data[:2] != b"\xff\xd8":
        return None
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
        elif marker in _JPEG_SOF:
            if i + 9 > n:
                return None
            return (data[i + 5] << 8 | data[i + 6]), (data[i + 7] << 8 | data[i + 8])
        elif marker == 0xDA:  # a scan before any frame
            return None
        elif marker == 0x01 or 0xD0 <= marker <= 0xD8:  # markers without a length
            i += 2
        else:
            i += 2 + (data[i + 2] << 8 | data[i + 3])
    return None


def _decoded_shape(ext: str, data: bytes) -> tuple[int, int] | None:
    """(height, width) of a decoded image, or None when it does not decode.

    A JPEG is decoded at an eighth of its size (about 2x cheaper than in full) and its size
    read from its frame header; only when that decode fails, or its size is not the header's
    divided by 8, does the full decode decide. The verdict is the full decode's either way:
    libjpeg parses the same headers and entropy-decodes every coefficient at any scale, and a
    fuzz of 23,000 damaged files (truncations, flipped bits and bytes, inserted, deleted,
    zeroed and spliced ranges) found no file on which the two differ.
    """
    if ext in ("jpg", "jpeg") and (size := _jpeg_size(data)) is not None:
        small = decode_image(data, _REDUCED)
        if small is not None and small.shape[:2] == (-(-size[0] // 8), -(-size[1] // 8)):
            return size
    return _full_shape(ext, data)


def _full_shape(ext: str, data: bytes) -> tuple[int, int] | None:
    """(height, width) of an image decoded in full, or None when it does not decode."""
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
        data = read_bytes(os.path.join(root, rel))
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


@dataclass(frozen=True)
class _UnitTask:
    """A work unit of the files pass: some files of one folder (a block's patches and JSONs,
    a city's tiles, one city raster), read and checked on a worker."""

    root: Path
    plans: tuple[_FilePlan, ...]
    deep: bool


@dataclass
class _UnitResult:
    """What a unit found, in its files' order: bytes read, findings, and the valid sample
    JSONs (metadata.csv row, path, and each :data:`_MATCH` field as a column)."""

    size: int = 0
    raws: list[_Raw] = field(default_factory=list)
    rows: list[int] = field(default_factory=list)
    rels: list[str] = field(default_factory=list)
    columns: list[list[Any]] = field(default_factory=lambda: [[] for _ in _MATCH])


def _inspect_unit(task: _UnitTask) -> _UnitResult:
    """Every file of one unit, through :func:`_inspect`."""
    out = _UnitResult()
    for plan in task.plans:
        res = _inspect(task.root, plan, task.deep)
        out.size += res.size
        out.raws += res.raws
        if res.values is not None and plan.sample_row is not None:
            out.rows.append(plan.sample_row)
            out.rels.append(plan.rel)
            for column, value in zip(out.columns, res.values, strict=True):
                column.append(value)
    return out
