"""``io.codecs``' file primitives: ``read_bytes`` gives the bytes ``Path.read_bytes`` gives,
with the same errors; ``write_bytes`` and ``write_array`` write what ``Path.write_bytes`` and
``np.save`` write, handing the kernel at most ``WRITE_CHUNK`` bytes per call; and
``encode_image`` leaves a padding channel out."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from bearing_data.io import codecs
from bearing_data.io.codecs import (
    WRITE_CHUNK,
    FileRecord,
    encode_image,
    read_bytes,
    write_array,
    write_bytes,
    write_parts,
)


@pytest.mark.parametrize("size", [0, 1, 4095, 4096, 70_000, 3 << 20])
def test_read_bytes_gives_the_file(tmp_path: Path, size: int) -> None:
    data = np.random.default_rng(size).integers(0, 256, size, dtype=np.uint8).tobytes()
    path = tmp_path / "f.bin"
    path.write_bytes(data)
    assert read_bytes(str(path)) == data == path.read_bytes()


@pytest.mark.parametrize(
    ("name", "error"), [("missing.bin", FileNotFoundError), ("folder", IsADirectoryError)]
)
def test_read_bytes_fails_as_open_does(tmp_path: Path, name: str, error: type[OSError]) -> None:
    (tmp_path / "folder").mkdir()
    path = tmp_path / name
    with pytest.raises(error) as want:
        path.read_bytes()
    with pytest.raises(error) as got:
        read_bytes(str(path))
    assert got.value.strerror == want.value.strerror


@pytest.fixture
def write_sizes(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The length of every buffer the codecs hand to ``os.write``."""
    sizes: list[int] = []
    real = os.write

    def write(fd: int, data: bytes | memoryview) -> int:
        sizes.append(len(memoryview(data).cast("B")))
        return real(fd, data)

    monkeypatch.setattr(codecs.os, "write", write)
    return sizes


@pytest.mark.parametrize("size", [0, 5, WRITE_CHUNK, WRITE_CHUNK + 1, 5 * WRITE_CHUNK // 2])
def test_write_bytes_writes_the_data_in_chunks(
    tmp_path: Path, write_sizes: list[int], size: int
) -> None:
    data = np.random.default_rng(size).integers(0, 256, size, dtype=np.uint8).tobytes()
    write_bytes(str(tmp_path / "f.bin"), data)
    (tmp_path / "g.bin").write_bytes(data)
    assert (tmp_path / "f.bin").read_bytes() == (tmp_path / "g.bin").read_bytes()
    assert sum(write_sizes) == size
    assert all(0 < n <= WRITE_CHUNK for n in write_sizes)
    assert len(write_sizes) == -(-size // WRITE_CHUNK)  # the fewest calls


@pytest.mark.parametrize(
    "array",
    [
        np.arange(3 * 1024 * 700, dtype=np.uint8).reshape(1024, 700, 3),  # > 2 chunks
        np.arange(3 * 1024 * 700, dtype=np.uint8).reshape(1024, 700, 3)[:, ::-1, ::-1],
        np.random.default_rng(0).random((300, 500)) > 0.5,
        np.linspace(-5, 5, 4000, dtype=np.float32).reshape(40, 100).T,  # Fortran order
        np.zeros((0, 3), np.int16),
        np.array(7.5),
    ],
    ids=["bgr", "reversed-view", "mask", "fortran-float32", "empty", "scalar"],
)
def test_write_array_writes_what_np_save_writes(
    tmp_path: Path, write_sizes: list[int], array: np.ndarray
) -> None:
    write_array(tmp_path / "a.npy", array)
    np.save(tmp_path / "b.npy", array)
    assert (tmp_path / "a.npy").read_bytes() == (tmp_path / "b.npy").read_bytes()
    assert all(n <= WRITE_CHUNK for n in write_sizes)
    back = np.load(tmp_path / "a.npy", mmap_mode="r")
    assert back.dtype == array.dtype and np.array_equal(back, array)


def test_write_array_refuses_object_arrays(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="object"):
        write_array(tmp_path / "a.npy", np.array([{"a": 1}], dtype=object))
    assert not (tmp_path / "a.npy").exists()


def test_write_bytes_counts_bytes_of_any_buffer(tmp_path: Path, write_sizes: list[int]) -> None:
    """A buffer of 8-byte items (here a float64 array's memoryview) is written whole, and its
    chunks are counted in bytes, not items."""
    values = np.arange(WRITE_CHUNK // 4, dtype=np.float64)  # 2 MiB of data
    write_bytes(str(tmp_path / "f.bin"), memoryview(values))
    assert (tmp_path / "f.bin").read_bytes() == values.tobytes()
    assert write_sizes == [WRITE_CHUNK, WRITE_CHUNK]


@pytest.mark.parametrize(
    "sizes", [[], [0], [3, 0, 5], [WRITE_CHUNK - 1, 2, WRITE_CHUNK + 7], [5 * WRITE_CHUNK // 2]]
)
def test_write_parts_writes_the_joined_parts(
    tmp_path: Path, write_sizes: list[int], sizes: list[int]
) -> None:
    rng = np.random.default_rng(len(sizes))
    parts = [rng.integers(0, 256, n, dtype=np.uint8).tobytes() for n in sizes]
    write_parts(tmp_path / "f.bin", parts)
    joined = b"".join(parts)
    assert (tmp_path / "f.bin").read_bytes() == joined
    assert all(0 < n <= WRITE_CHUNK for n in write_sizes)
    assert sum(write_sizes) == len(joined)
    # the record of the parts is the record of the joined bytes (hashlib over the whole)
    assert FileRecord.of_parts("f.bin", parts) == FileRecord(
        "f.bin", len(joined), hashlib.sha256(joined).hexdigest()
    )


@pytest.mark.parametrize("fmt", ["jpg", "png"])
def test_a_padding_channel_is_not_encoded(fmt: str) -> None:
    """A BGRX image encodes to the bytes of its BGR copy, whatever the padding holds, and
    decodes to three channels (OpenCV's JPEG writer drops the fourth itself: this pins it)."""
    rng = np.random.default_rng(5)
    bgr = cv2.GaussianBlur(rng.integers(0, 256, (48, 64, 3), dtype=np.uint8), (0, 0), 2)
    bgrx = np.dstack([bgr, rng.integers(0, 256, (48, 64), dtype=np.uint8)])
    data = encode_image(bgrx, fmt, 95, bgr=True)
    assert data == encode_image(bgr, fmt, 95, bgr=True)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded.shape == (48, 64, 3)
    if fmt == "png":
        assert np.array_equal(decoded, bgr)
