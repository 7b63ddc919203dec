"""UAV views from the query epoch (``uav: {source: query}``), on a 768 px synthetic city: at
gap 0 they are the reference views, at gap 1.0 the same geometry over another look; build and
``render --source query`` agree; a city without a query epoch is refused in one line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import rasterio
import yaml
from numpy.typing import NDArray
from typer.testing import CliRunner

from bearing_data.build import build_recipe_file
from bearing_data.cli import app
from bearing_data.schemas import validator
from bearing_data.sources.synth.epoch import generate_query_epoch
from bearing_data.sources.synth.epoch_spec import QueryEpochSpec
from bearing_data.validation import check_dataset

SIZE, SEED, CITY = 768, 3, "q2bc"


def recipe(tmp: Path, name: str, gap: float | None, source: str | None) -> Path:
    synthetic: dict[str, Any] = {"seed": SEED, "size": SIZE}
    if gap is not None:
        synthetic["query"] = {"gap": gap}
    uav: dict[str, Any] = {"tilt_deg": [10, 30], "per_block": 2}
    if source is not None:
        uav["source"] = source
    data = {"name": "uq", "seed": 5, "sampling": {"per_block": 2}, "uav": uav,
            "cities": [{"id": CITY, "synthetic": synthetic}]}  # fmt: skip
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def build(tmp: Path, name: str, gap: float | None, source: str | None) -> Path:
    out = tmp / name
    build_recipe_file(recipe(tmp, name, gap, source), out)
    return out


def views(root: Path) -> dict[str, tuple[dict[str, Any], bytes]]:
    """Every sample's ``uav`` object and UAV image bytes, by sample id."""
    meta = pd.read_csv(root / "metadata.csv", dtype=str, keep_default_na=False)
    out = {}
    for _, row in meta[meta["uav_path"] != ""].iterrows():
        doc = json.loads((root / row["json_path"]).read_text())
        out[row["sample_id"]] = (doc["uav"], (root / row["uav_path"]).read_bytes())
    return out


def decode(data: bytes) -> NDArray[np.float32]:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    return img.astype(np.float32)


def edges(img: NDArray[np.float32]) -> NDArray[np.float32]:
    """Gradient magnitude, normalised: what stays of a view when sun, season and sensor
    change its look (building and road edges)."""
    gx, gy = cv2.Sobel(img, cv2.CV_32F, 1, 0), cv2.Sobel(img, cv2.CV_32F, 0, 1)
    mag = np.hypot(gx, gy)
    return (mag - mag.mean()) / (mag.std() + 1e-6)


def read(path: Path) -> NDArray[Any]:
    with rasterio.open(path) as ds:
        return ds.read()


def test_gap_zero_query_views_are_the_reference_views(tmp_path: Path) -> None:
    ref = build(tmp_path, "ref", 0.0, None)
    query = build(tmp_path, "query", 0.0, "query")
    # the epoch at gap 0 is the reference image over the same heights (an independent render)
    epoch = generate_query_epoch(SIZE, 0.25, SEED, QueryEpochSpec.from_dict({"gap": 0.0}))
    city_dsm = read(ref / f"cities/{CITY}/dsm.tif")[0]
    assert np.array_equal(read(query / f"cities/{CITY}/query_dsm.tif")[0], epoch.dsm)
    assert np.array_equal(epoch.dsm, city_dsm)
    a, b = views(ref), views(query)
    assert a.keys() == b.keys() and len(a) == 8
    camera = validator("uav-camera")
    for sid, (uav_a, img_a) in a.items():
        uav_b, img_b = b[sid]
        assert img_a == img_b, sid
        assert "epoch" not in uav_a and uav_b.pop("epoch") == "query"
        assert uav_a["renderer"].pop("dsm") == f"cities/{CITY}/dsm.tif"
        assert uav_b["renderer"].pop("dsm") == f"cities/{CITY}/query_dsm.tif"
        assert uav_a == uav_b
        camera.validate({**uav_b, "epoch": "query", "renderer": {
            **uav_b["renderer"], "dsm": f"cities/{CITY}/query_dsm.tif"}})  # fmt: skip
    manifest = json.loads((query / "manifest.json").read_text())
    assert manifest["recipe"]["uav"]["source"] == "query"
    assert manifest["uav"]["spec"]["source"] == "query"
    assert "source" not in json.loads((ref / "manifest.json").read_text())["recipe"]["uav"]
    record = json.loads((query / f"cities/{CITY}/city.json").read_text())
    validator("city").validate(record)
    assert record["query"]["dsm"] == f"cities/{CITY}/query_dsm.tif"
    assert check_dataset(query).ok


def test_gap_one_query_views_differ_in_look_not_in_geometry(tmp_path: Path) -> None:
    ref = build(tmp_path, "ref", 1.0, None)
    query = build(tmp_path, "query", 1.0, "query")
    epoch = generate_query_epoch(SIZE, 0.25, SEED, QueryEpochSpec.from_dict({"gap": 1.0}))
    assert np.array_equal(read(query / f"cities/{CITY}/query_dsm.tif")[0], epoch.dsm)
    a, b = views(ref), views(query)
    assert a.keys() == b.keys()
    diffs, shifts = [], []
    for sid, (uav_a, img_a) in a.items():
        uav_b, img_b = b[sid]
        ga, gb = decode(img_a), decode(img_b)
        diffs.append(float(np.abs(ga - gb).mean()))
        # same pose, same camera: footprint and intrinsics/extrinsics of the record agree
        assert uav_a["camera"] == uav_b["camera"], sid
        (dx, dy), _ = cv2.phaseCorrelate(edges(ga), edges(gb))
        shifts.append(float(np.hypot(dx, dy)))
    # JPEG q95 noise is ~1 grey level; the epochs differ by sun, season, changes and sensor
    assert float(np.mean(diffs)) > 15.0, diffs
    assert float(np.median(shifts)) < 1.0, shifts


def test_render_source_query_matches_the_build(tmp_path: Path) -> None:
    built = build(tmp_path, "built", 1.0, "query")
    plain = build(tmp_path, "plain", 1.0, None)
    before = views(plain)
    res = CliRunner().invoke(app, ["render", str(plain), "--source", "query"])
    assert res.exit_code == 0, res.output
    after, want = views(plain), views(built)
    assert after.keys() == want.keys()
    for sid, (uav, img) in after.items():
        assert img == want[sid][1] and img != before[sid][1], sid
        assert uav == want[sid][0], sid
    manifest = json.loads((plain / "manifest.json").read_text())
    assert manifest["recipe"]["uav"]["source"] == "query"
    res = CliRunner().invoke(app, ["render", str(plain), "--source", "reference"])
    assert res.exit_code == 0, res.output
    again = views(plain)
    assert all(again[sid][1] == before[sid][1] for sid in before)
    assert json.loads((plain / "manifest.json").read_text())["recipe"]["uav"]["source"] == (
        "reference"
    )


def test_source_query_without_a_query_epoch_is_one_line(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["build", str(recipe(tmp_path, "none", None, "query")),
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and f"city '{CITY}' has no query epoch" in lines[0]
    assert "synthetic.query" in lines[0] and "Traceback" not in res.output
    assert not out.exists()

    plain = build(tmp_path, "plain", None, None)
    listing = sorted(p.relative_to(plain) for p in plain.rglob("*"))
    res = CliRunner().invoke(app, ["render", str(plain), "--source", "query"])
    assert res.exit_code == 1, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "has no query epoch" in lines[0] and "--source reference" in lines[0]
    assert sorted(p.relative_to(plain) for p in plain.rglob("*")) == listing
    res = CliRunner().invoke(app, ["render", str(plain), "--source", "later"])
    assert res.exit_code == 2 and "Use --source reference or query" in res.output
