"""Output helpers: dataset-relative path checks and the JSON writer."""

from __future__ import annotations

import json
from pathlib import Path, PurePosixPath

import numpy as np
import pytest

from bearing_data.errors import OutputPathError
from bearing_data.io.codecs import json_bytes, write_bytes
from bearing_data.io.staging import relkey, safe_relpath


@pytest.mark.parametrize(
    ("rel", "key"),
    [
        ("sat/a/b.jpg", "sat/a/b.jpg"),
        ("sat//a/./b.jpg", "sat/a/b.jpg"),
        ("./manifest.json", "manifest.json"),
        ("tiles/", "tiles"),
        (PurePosixPath("a/b"), "a/b"),
        ("a/..b/c", "a/..b/c"),  # only a whole '..' component escapes
    ],
)
def test_relkey_normal_form(rel: str | PurePosixPath, key: str) -> None:
    assert relkey(rel) == key
    assert safe_relpath(rel) == PurePosixPath(key)
    assert str(PurePosixPath(rel)) == key  # the same normal form as pathlib's


@pytest.mark.parametrize("rel", ["/etc/passwd", "//x", "../x", "a/../../x", "a/..", "", ".", "./"])
def test_relkey_refuses_paths_that_escape(rel: str) -> None:
    with pytest.raises(OutputPathError, match="escapes the output folder"):
        relkey(rel)


def test_json_bytes_compact_and_indented() -> None:
    obj = {"a": [1, 2.5], "b": {"c": "é"}}
    assert json_bytes(obj) == b'{"a":[1,2.5],"b":{"c":"\xc3\xa9"}}\n'
    assert (
        json_bytes(obj, indent=True)
        == json.dumps(obj, indent=2, ensure_ascii=False).encode() + b"\n"
    )


def test_json_bytes_unwraps_numpy_exactly() -> None:
    """numpy values are written as the json module writes their Python values: a float32
    keeps its exact binary value (0.1f is 0.10000000149011612), not its short repr."""
    obj = {"f64": np.float64(0.1), "f32": np.float32(0.1), "i": np.int64(3), "arr": np.arange(2)}
    assert json.loads(json_bytes(obj)) == {
        "f64": 0.1,
        "f32": float(np.float32(0.1)),
        "i": 3,
        "arr": [0, 1],
    }
    assert b'"f32":0.10000000149011612' in json_bytes(obj)


def test_json_bytes_keys_and_refusals() -> None:
    assert json_bytes({1: "x"}) == b'{"1":"x"}\n'
    with pytest.raises(TypeError, match="not JSON serializable: set"):
        json_bytes({"s": {1}})


def test_json_bytes_round_trips_floats() -> None:
    values = [0.1 + 0.2, 1e-5, 1e16, -0.0, 5e-324, 1.7976931348623157e308, 123456.789]
    assert json.loads(json_bytes(values)) == values


def test_write_bytes_creates_and_truncates(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    write_bytes(str(target), b"x" * 70000)
    assert target.read_bytes() == b"x" * 70000
    write_bytes(str(target), b"short")  # an existing, longer file is truncated
    assert target.read_bytes() == b"short"
    write_bytes(str(target), b"")
    assert target.read_bytes() == b""
    with pytest.raises(FileNotFoundError):
        write_bytes(str(tmp_path / "missing" / "b.bin"), b"x")
