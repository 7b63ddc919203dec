"""The files pass's shortcuts give the answers of the slow ways they replace: the eighth-scale
JPEG check the verdict of a full OpenCV decode (on hundreds of damaged files), the orjson read
the values of ``json``, the work units every file once and in order, and the merged collectors
the findings of one collector.
"""

from __future__ import annotations

import json
import re

import cv2
import numpy as np
import pytest

from bearing_data.validation.documents import _loads
from bearing_data.validation.files import _units
from bearing_data.validation.inspection import _decoded_shape, _FilePlan, _jpeg_size
from bearing_data.validation.report import _Collector


def _jpeg(h: int, w: int, *params: int, gray: bool = False, seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0, 255, (max(h // 16, 2), max(w // 16, 2), 3)).astype(np.float32)
    img = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img + rng.normal(0, 20, img.shape), 0, 255).astype(np.uint8)
    if gray:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 95, *params])
    assert ok
    return buf.tobytes()


def _full_decode(data: bytes) -> tuple[int, int] | None:
    """The reference: OpenCV's full decode, as the validator did before."""
    arr = np.frombuffer(data, np.uint8)
    img = cv2.imdecode(arr, cv2.IMREAD_UNCHANGED) if arr.size else None
    return None if img is None else (int(img.shape[0]), int(img.shape[1]))


SOURCES = {
    "256 px": _jpeg(256, 256),
    "odd size": _jpeg(201, 250, seed=1),
    "progressive": _jpeg(96, 128, cv2.IMWRITE_JPEG_PROGRESSIVE, 1, seed=2),
    "grey": _jpeg(64, 80, gray=True, seed=3),
    "4:4:4": _jpeg(72, 72, cv2.IMWRITE_JPEG_SAMPLING_FACTOR, 0x111111, seed=4),
}


def _damaged(data: bytes, rng: np.random.Generator) -> bytes:
    """One random damage of the kinds a disk, a copy or a hand edit makes."""
    b = bytearray(data)
    n = len(b)
    kind = int(rng.integers(8))
    p = int(rng.integers(n))
    if kind == 0:
        return bytes(b[:p])  # truncated
    if kind == 1:
        for q in rng.integers(0, n, int(rng.integers(1, 6))):
            b[int(q)] ^= int(rng.integers(1, 256))  # flipped bytes anywhere
    elif kind == 2:
        b[int(rng.integers(min(n, 700)))] ^= int(rng.integers(1, 256))  # in the headers
    elif kind == 3:
        b[p] ^= 1 << int(rng.integers(8))  # one bit
    elif kind == 4:
        m = len(b[p : p + int(rng.integers(1, 400))])
        b[p : p + m] = bytes(m)  # a range zeroed
    elif kind == 5:
        del b[p : p + int(rng.integers(1, 60))]  # bytes deleted
    elif kind == 6:
        q = int(rng.integers(n))
        b[p:p] = b[q : q + int(rng.integers(1, 300))]  # a range repeated
    else:
        b += rng.integers(0, 256, int(rng.integers(1, 80)), dtype=np.uint8).tobytes()
    return bytes(b)


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_the_jpeg_check_gives_the_full_decode_verdict(name: str) -> None:
    data = SOURCES[name]
    assert _decoded_shape("jpg", data) == _full_decode(data) is not None
    rng = np.random.default_rng(sorted(SOURCES).index(name))
    verdicts = []
    for _ in range(120):
        bad = _damaged(data, rng)
        verdicts.append(_full_decode(bad))
        assert _decoded_shape("jpg", bad) == verdicts[-1]
    assert None in verdicts and any(v is not None for v in verdicts)  # both kinds were met


def test_the_jpeg_size_is_the_frame_header() -> None:
    for data in SOURCES.values():
        assert _jpeg_size(data) == _full_decode(data)
    assert _jpeg_size(b"\x89PNG\r\n\x1a\n") is None
    assert _jpeg_size(b"\xff\xd8\xff\xda\x00\x02") is None  # a scan before any frame
    assert _decoded_shape("jpg", b"") is None
    data = SOURCES["256 px"]
    sof = data.index(b"\xff\xc0")
    wider = data[: sof + 7] + b"\x01\x08" + data[sof + 9 :]  # the header says 264 px wide
    assert _jpeg_size(wider) == (256, 264) == _full_decode(wider) == _decoded_shape("jpg", wider)


DOCUMENTS = [
    b'{"a": [1, 2.5, -0.0, "x"], "b": {"c": null, "d": true}}',
    b'{"a": 0.0025449799268402132, "b": 1e-320, "c": -9223372036854775808}',
    b'{"big": 12345678901234567890123}',  # past 64 bits: an int for json, a float for orjson
    b'{"neg": -9223372036854775809}',
    b'{"n": NaN, "i": -Infinity}',
    b'{"x": 1e400}',  # json reads infinity
    b'"\\ud800"',  # a lone surrogate
    b'{"a": 1, "a": 2}',
    b'\xef\xbb\xbf{"bom": 1}',  # orjson refuses a byte-order mark, json reads past it
    "\u00e9t\u00e9".join(['{"s": "', '"}']).encode(),
]


@pytest.mark.parametrize("data", DOCUMENTS)
def test_loads_reads_what_json_reads(data: bytes) -> None:
    doc, finite = _loads(data)
    want = json.loads(data)
    assert repr(doc) == repr(want)  # the same values and types (1 is not 1.0)
    if finite:  # only claimed when no NaN or infinity is there
        assert "nan" not in repr(doc) and "inf" not in repr(doc)
    if b"NaN" in data or b"1e400" in data:
        assert not finite


@pytest.mark.parametrize("data", [b"", b"{", b"[1,]", b'{"a": "\xff"}', b"{} x"])
def test_loads_refuses_what_json_refuses(data: bytes) -> None:
    try:
        json.loads(data)
    except ValueError as exc:
        want = str(exc)
    with pytest.raises(ValueError, match=f"^{re.escape(want)}$"):
        _loads(data)


def test_units_hold_every_file_once_in_order() -> None:
    rels = (
        ["cities/a/city.json", "cities/a/dsm.tif", "cities/a/rsi.json", "cities/a/rsi.tif"]
        + ["metadata.csv", "tiles.csv"]
        + [f"sat/a/b00_00/s{i:04d}.{e}" for i in range(600) for e in ("jpg", "json")]
        + [f"sat/a/b00_01/s{i:03d}.jpg" for i in range(3)]
    )
    plans = [_FilePlan(rel) for rel in sorted(rels)]
    units = _units(plans)
    assert [p for unit in units for p in unit] == plans
    assert [len(u) for u in units] == [1, 1, 1, 1, 1, 512, 512, 176, 3, 1]  # tiles.csv last
    for unit in units:
        assert len({p.rel.rpartition("/")[0] for p in unit}) == 1
        tifs = [p for p in unit if p.rel.endswith(".tif")]
        assert not tifs or len(unit) == 1


def _collect(findings: list[tuple[str, ...]], max_errors: int) -> _Collector:
    col = _Collector(max_errors)
    for f in findings:
        col.add(*f)
    return col


@pytest.mark.parametrize("max_errors", [0, 2, 5, 100])
def test_merged_collectors_equal_one_collector(max_errors: int) -> None:
    findings = [(f"check.{i % 3}", f"file {i}", "found", "expected") for i in range(12)]
    parts = [findings[:4], findings[4:5], [], findings[5:]]
    merged = _Collector(max_errors)
    for part in parts:
        merged.extend(_collect(part, max_errors))
    one = _collect(findings, max_errors)
    assert merged.findings == one.findings and merged.counts == one.counts
