"""``io.codecs.read_bytes``: the bytes ``Path.read_bytes`` gives, and the same errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bearing_data.io.codecs import read_bytes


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
