"""Bytes in and out: the one atomic write, file hash, JSON encoder and image codec.

Every file the toolkit writes goes through :func:`write_bytes` (inside a stage) or
:func:`write_atomic` (a lone file: write a ``.part`` beside it, then rename), the build's
pixel cache through :func:`write_array`; every image is read by :func:`read_image` and
encoded by :func:`encode_image`.
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import orjson
from numpy.typing import NDArray

from bearing_data.errors import ImageReadError, OutputPathError, ParameterError

__all__ = [
    "FileRecord",
    "atomic_path",
    "decode_image",
    "encode_image",
    "hash_file",
    "json_bytes",
    "read_bytes",
    "read_image",
    "sha256_hex",
    "write_array",
    "write_atomic",
    "write_bytes",
    "write_parts",
]


@dataclass(frozen=True)
class FileRecord:
    """A file written under the dataset root: POSIX relative path, size in bytes, sha256."""

    path: str
    size: int
    sha256: str

    @classmethod
    def of(cls, path: str, data: bytes) -> FileRecord:
        """The record of ``data`` written at ``path``."""
        return cls(path, len(data), sha256_hex(data))

    @classmethod
    def of_parts(cls, path: str, parts: Sequence[bytes]) -> FileRecord:
        """The record of the concatenation of ``parts`` (:func:`write_parts`)."""
        h = hashlib.sha256()
        for part in parts:
            h.update(part)
        return cls(path, sum(map(len, parts)), h.hexdigest())


def sha256_hex(data: bytes) -> str:
    """sha256 hex digest of bytes in memory (:func:`hash_file` for a file on disk)."""
    return hashlib.sha256(data).hexdigest()


def hash_file(path: Path) -> str:
    """sha256 hex digest of a file, read in chunks."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()  # the exact float64 value of a float32, like the json module
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def json_bytes(obj: Any, *, indent: bool = False) -> bytes:
    """``obj`` as UTF-8 JSON with a trailing newline: compact, or indented by 2 spaces.

    orjson, because a build writes one JSON per sample and it serialises them about 15x
    faster than the standard library (3.4 against 50.9 us for a sample's record). Numpy
    values are unwrapped; keys that are not strings are written as strings.
    """
    option = orjson.OPT_APPEND_NEWLINE | orjson.OPT_NON_STR_KEYS
    if indent:
        option |= orjson.OPT_INDENT_2
    return orjson.dumps(obj, default=_json_default, option=option)


def decode_image(data: bytes, mode: int = cv2.IMREAD_COLOR) -> NDArray[Any] | None:
    """Encoded image bytes (JPEG, PNG, ...) as an array (BGR by default; ``mode`` is an
    OpenCV ``IMREAD_*`` flag), or None when they do not decode."""
    arr = np.frombuffer(data, dtype=np.uint8)
    img = cv2.imdecode(arr, mode) if arr.size else None
    return None if img is None else np.asarray(img)


def read_image(path: Path, *, rgb: bool = False, fix: str | None = None) -> NDArray[np.uint8]:
    """An image file as a uint8 BGR array (RGB with ``rgb``); :class:`ImageReadError` naming
    the file (and ``fix``, if given) when it cannot be read or decoded."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ImageReadError(path, exc.strerror or str(exc), fix) from exc
    img = decode_image(data, _IMREAD_RGB if rgb and _IMREAD_RGB is not None else cv2.IMREAD_COLOR)
    if img is None:
        raise ImageReadError(path, "OpenCV could not decode it", fix)
    if rgb and _IMREAD_RGB is None:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.asarray(img, dtype=np.uint8)


#: OpenCV >= 4.10 decodes straight to RGB (the same pixels as BGR then swapped, one pass less).
_IMREAD_RGB: int | None = getattr(cv2, "IMREAD_COLOR_RGB", None)


def encode_image(
    image: NDArray[np.uint8], fmt: str, jpeg_quality: int = 95, *, bgr: bool = False
) -> bytes:
    """Encode an RGB (or, with ``bgr=True``, BGR) array as JPEG or PNG bytes (deterministic).

    With ``bgr=True`` the array may also be BGRX, a fourth channel of padding (the patch of a
    four-channel warp source, :func:`bearing_data.build.rendering.block_source`), which is
    not encoded: OpenCV's JPEG writer reads the first three channels itself (the same bytes
    as from the BGR copy, which a test checks), and a PNG gets them copied out first."""
    if not bgr:
        image = np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2BGR), dtype=np.uint8)
    elif fmt != "jpg" and image.ndim == 3 and image.shape[2] == 4:
        image = np.asarray(cv2.cvtColor(image, cv2.COLOR_BGRA2BGR), dtype=np.uint8)
    if fmt == "jpg":
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    elif fmt == "png":
        ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    else:
        raise ParameterError(f"unknown image format '{fmt}'", "use jpg or png")
    if not ok:
        raise OutputPathError(f"OpenCV could not encode a {fmt} image")
    return bytes(buf.tobytes())


PART_SUFFIX = ".part"


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that needs a file name (rasterio,
    numpy, torch): renamed to ``path`` when the block succeeds, removed when it fails, so a
    reader (or a resumed run) never sees half a file."""
    part = Path(f"{os.fspath(path)}{PART_SUFFIX}")
    try:
        yield part
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as part:
        write_bytes(os.fspath(part), data)


#: Flags of :func:`write_bytes`: create or truncate, write only, no inheritance by children.
_WRITE_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC | getattr(os, "O_BINARY", 0)


_DIGIT_MASK = bytes(0x30 if 0x30 <= b <= 0x39 else 0x2E if b == 0x2E else 0x20 for b in range(256))
_LONG_RUN = b"0" * 19


def _long_integer(data: bytes) -> bool:
    """Whether ``data`` may hold an integer of 19 digits or more (orjson reads integers past
    64 bits as floats, ``json`` as integers): a run of 19 digits that follows no digit or
    ``.`` (a fraction's digits follow a ``.``). One ``bytes.translate`` and one search, about
    six times cheaper than a regular expression."""
    mask = data.translate(_DIGIT_MASK)
    return mask.startswith(_LONG_RUN) or b" " + _LONG_RUN in mask


def fast_json_loads(data: bytes) -> Any:
    """``data`` read by orjson (about 5x faster than ``json``) where that gives exactly what
    ``json.loads`` gives; ``ValueError`` where ``json`` must decide: what orjson refuses (NaN,
    Infinity, lone surrogates, a byte-order mark, out-of-range numbers) and documents that may
    hold integers of 19 digits or more."""
    if _long_integer(data):
        raise ValueError("may hold an integer past 64 bits: json reads it")
    return orjson.loads(data)


def read_bytes(path: str) -> bytes:
    """The bytes of the file at ``path``, with four system calls (open, fstat, read, close)
    and no Python file object: about 3x cheaper than ``Path.read_bytes`` on small files (the
    validator reads two per sample). Errors are the ``OSError`` that ``open`` would raise."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
    try:
        size = os.fstat(fd).st_size
        data = os.read(fd, size + 1)  # one byte more: it grew since fstat if that comes back
        if len(data) == size:
            return data
        parts = [data]  # grown, or a short read (Linux reads at most 2 GiB at once)
        while chunk := os.read(fd, 1 << 24):
            parts.append(chunk)
        return b"".join(parts)
    finally:
        os.close(fd)


#: The most one ``write`` call hands the kernel. Linux sizes the page-cache folios of a
#: buffered write by the call's length, and a call of 2 MiB or more takes 2 MiB folios; on a
#: virtual machine whose host has reclaimed the guest's free 2 MiB blocks, filling those
#: costs about 30x more CPU than 1 MiB calls (48 MB: 612 ms against 18 ms, medians of 8,
#: ``benchmarks/write_chunks.py``). Small files are one call either way.
WRITE_CHUNK = 1 << 20


def write_bytes(path: str, data: bytes, *, dir_fd: int | None = None) -> None:
    """Write ``data`` to ``path`` (created or truncated) with the three system calls it
    needs (open, write, close), not the six of a Python file object: a build writes two
    files per sample (larger data in :data:`WRITE_CHUNK` calls). With ``dir_fd`` (an open
    folder), ``path`` is a name in that folder, and the kernel does not walk the folder's
    path again for every file."""
    _write_parts(path, [memoryview(data)], dir_fd)


def write_parts(path: str | Path, parts: Sequence[bytes]) -> None:
    """:func:`write_bytes` of the concatenation of ``parts``, without making it: a large file
    built in pieces (``metadata.csv``, a city at a time) is written from the pieces, as a
    joined copy would be memory touched for the first time (slow on a virtual machine whose
    host takes freed memory back: ``benchmarks/fresh_memory.py``)."""
    _write_parts(path, [memoryview(p) for p in parts])


def _write_parts(path: str | Path, parts: list[memoryview], dir_fd: int | None = None) -> None:
    """Create or truncate ``path`` and write ``parts`` in turn, in calls of at most
    :data:`WRITE_CHUNK` bytes (lengths in bytes, whatever each buffer's items)."""
    fd = os.open(path, _WRITE_FLAGS, 0o666, dir_fd=dir_fd)
    try:
        for part in parts:
            view = part.cast("B")
            while view:
                view = view[os.write(fd, view[:WRITE_CHUNK]) :]
    finally:
        os.close(fd)


def write_array(path: str | Path, array: NDArray[Any]) -> None:
    """Write ``array`` to ``path`` as the ``.npy`` file ``np.save`` writes (a version 1.0
    header, then the data in C order, or in Fortran order for an array laid out so), with
    :func:`write_bytes`' chunked writes: ``np.save`` hands the kernel the whole array in one
    call (see :data:`WRITE_CHUNK`)."""
    if array.dtype.hasobject:
        raise ValueError("write_array writes plain data; np.save pickles object arrays")
    fields = np.lib.format.header_data_from_array_1_0(array)
    data = array.T if fields["fortran_order"] else array  # either way C-contiguous below
    if not data.flags.c_contiguous:
        data = data.copy(order="C")
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, fields)
    _write_parts(path, [header.getbuffer(), data.reshape(-1).view(np.uint8).data])
