"""sample --poses: one sample per given pose, exactly there, labels as for a drawn pose, every
pose that cannot be sampled reported with its reason.

Expected values come from pyproj and rasterio directly (the city GeoTIFF's transform and CRS),
never from the georeference code the samples were made with.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import rasterio
from pyproj import Geod, Proj, Transformer

from bearing_data.build import sample_dataset, tile_image
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.io.manifest import read_manifest
from bearing_data.uav.pose_table import read_pose_file
from bearing_data.validation import check_dataset
from bearing_data.validation.tables import validate_csv

GEOD = Geod(ellps="WGS84")


@pytest.fixture
def tiled(tmp_path: Path, make_geotiff: Callable[..., Any]) -> Path:
    """A 768 px GeoTIFF city (EPSG:32654, 2x2 blocks) tiled, its right 68 px black (nodata)."""
    rgb = np.random.default_rng(4).integers(30, 220, (768, 768, 3), dtype=np.uint8)
    rgb[:, 700:] = 0
    make_geotiff(tmp_path / "city.tif", rgb=rgb)
    root = tmp_path / "ds"
    tile_image(tmp_path / "city.tif", root, city_id="g1bc", black_border=True)
    return root


def _city(root: Path) -> tuple[Any, str]:
    with rasterio.open(root / "cities" / "g1bc" / "rsi.tif") as ds:
        return ds.transform, ds.crs.to_string()


def _lonlat(root: Path, u: float, v: float) -> tuple[float, float]:
    """WGS84 of a city pixel, by rasterio's transform and pyproj."""
    tf, crs = _city(root)
    x, y = tf @ (u, v)
    lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
    return float(lon), float(lat)


def _write(path: Path, rows: list[dict[str, Any]]) -> Path:
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def _angle(a: float, b: float) -> float:
    d = abs(a - b) % 360
    return min(d, 360 - d)


def test_samples_sit_exactly_at_the_poses(tiled: Path, tmp_path: Path) -> None:
    pixels = [(200.5, 210.25, -30.0), (500.0, 250.0, 359.9999), (300.0, 600.0, 123.456789)]
    rows = []
    for k, (u, v, h) in enumerate(pixels):
        lon, lat = _lonlat(tiled, u, v)
        rows.append({"image": f"p{k}.jpg", "lon": lon, "lat": lat, "heading": h,
                     "sample_id": f"mine-{k}"})  # fmt: skip
    poses = _write(tmp_path / "flight.csv", rows)
    report = sample_dataset(tiled, poses=poses)
    assert report.poses == {"sampled": 3, "outside_city": 0, "outside_blocks": 0, "nodata": 0}
    meta = pd.read_csv(tiled / "metadata.csv")
    assert len(meta) == 3
    proj = Proj(_city(tiled)[1])
    for r in rows:
        doc = json.loads(next(
            (tiled / p).read_text() for p in meta["json_path"]
            if json.loads((tiled / p).read_text())["pose"]["image"] == r["image"]
        ))  # fmt: skip
        lon, lat = _lonlat(tiled, *doc["center_px"])  # independently, from the recorded pixel
        _, _, dist = GEOD.inv(lon, lat, r["lon"], r["lat"])
        assert dist < 0.01
        assert _angle(doc["true_heading_deg"], r["heading"]) < 1e-6
        # the grid heading label: true heading minus PROJ's meridian convergence there
        conv = proj.get_factors(r["lon"], r["lat"]).meridian_convergence
        assert _angle(doc["heading_deg"], r["heading"] - conv) < 1e-6
        pose = doc["pose"]
        assert pose["pose_source"] == "file:flight.csv" and pose["pose_id"] == r["sample_id"]
        assert pose["sha256"] == read_pose_file(poses).sha256 and pose["ground_offset_m"] == 0
    manifest = read_manifest(tiled)
    assert manifest["poses"]["pose_source"] == "file:flight.csv"
    assert manifest["poses"]["file"] == "../flight.csv" and manifest["poses"]["sampled"] == 3
    assert check_dataset(tiled).ok


def test_poses_outside_or_over_nodata_are_reported(tiled: Path, tmp_path: Path) -> None:
    lon_ok, lat_ok = _lonlat(tiled, 250.0, 250.0)
    lon_margin, lat_margin = _lonlat(tiled, 60.0, 400.0)  # outer 128 px margin
    lon_black, lat_black = _lonlat(tiled, 620.0, 250.0)  # in block (1, 0), footprint on black
    rows = [
        {"lon": lon_ok, "lat": lat_ok, "heading": 10},
        {"lon": lon_margin, "lat": lat_margin, "heading": 10},
        {"lon": lon_black, "lat": lat_black, "heading": 10},
        {"lon": 2.35, "lat": 48.85, "heading": 10},  # Paris
    ]
    report = sample_dataset(tiled, poses=_write(tmp_path / "p.csv", rows))
    assert report.poses == {"sampled": 1, "outside_city": 1, "outside_blocks": 1, "nodata": 1}
    table = pd.read_csv(tiled / "poses" / "report.csv", keep_default_na=False)
    assert list(table["status"]) == ["sampled", "outside_blocks", "nodata", "outside_city"]
    assert table["sample_id"][0] == "g1bc_b00_00_s000" and table["reason"][0] == ""
    assert "outside every block" in table["reason"][1] and "nodata" in table["reason"][2]
    assert validate_csv("pose-report", tiled / "poses" / "report.csv") == []
    assert len(pd.read_csv(tiled / "metadata.csv")) == 1
    # drawn samples replace the given ones: the poses report and section go with them
    sample_dataset(tiled, per_block=2)
    assert "poses" not in read_manifest(tiled) and not (tiled / "poses").exists()
    assert check_dataset(tiled).ok


def test_a_tilted_pose_is_sampled_where_its_optical_axis_meets_the_ground(
    tiled: Path, tmp_path: Path
) -> None:
    lon, lat = _lonlat(tiled, 256.0, 300.0)
    rows = [{"lon": lon, "lat": lat, "heading": 90.0, "tilt": 30.0, "altitude": 20.0}]
    sample_dataset(tiled, poses=_write(tmp_path / "p.csv", rows))
    meta = pd.read_csv(tiled / "metadata.csv")
    doc = json.loads((tiled / meta["json_path"][0]).read_text())
    glon, glat = _lonlat(tiled, *doc["center_px"])
    az, _, dist = GEOD.inv(lon, lat, glon, glat)
    assert dist == pytest.approx(20.0 * np.tan(np.radians(30.0)), abs=0.01)
    assert _angle(az, 90.0) < 1e-6
    assert doc["pose"]["ground_offset_m"] == pytest.approx(dist, abs=0.01)


def test_every_pose_outside_is_refused_and_nothing_written(tiled: Path, tmp_path: Path) -> None:
    before = (tiled / "manifest.json").read_bytes()
    poses = _write(tmp_path / "p.csv", [{"lon": 2.35, "lat": 48.85, "heading": 0}] * 2)
    with pytest.raises(DatasetError, match=r"none of the 2 poses .* \(outside_city 2\)"):
        sample_dataset(tiled, poses=poses)
    assert (tiled / "manifest.json").read_bytes() == before
    assert not (tiled / "metadata.csv").exists()
    with pytest.raises(ParameterError, match="--per-block and --poses"):
        sample_dataset(tiled, poses=poses, per_block=3)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("lon,lat\n1,2\n", "lacks column(s) heading"),
        ("lon,lat,heading\n1,95,0\n", "row 1: lat 95 is outside [-90, 90]"),
        ("lon,lat,heading\n1,2,0\n1,2,north\n", "row 2: heading 'north' is not a number"),
        ("lon,lat,heading\n1,2,\n", "row 1: heading is missing"),
        ("lon,lat,heading,tilt\n1,2,0,90\n", "tilt 90 is outside [0, 90)"),
        ("lon,lat,heading,image\n1,2,0,a.jpg\n1,2,0,a.jpg\n", "'a.jpg' appears in rows 1 and 2"),
        ("lon,lat,heading\n", "has no poses"),
    ],
)
def test_bad_poses_files(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(ParameterError) as err:
        read_pose_file(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_json_poses_and_aliases(tmp_path: Path) -> None:
    path = tmp_path / "p.json"
    pose = {"longitude": 1.5, "latitude": 2.5, "true_heading_deg": -90, "file": "x.jpg"}
    path.write_text(json.dumps({"poses": [pose]}))
    table = read_pose_file(path).table
    assert table.loc[0, ["lon", "lat", "heading"]].tolist() == [1.5, 2.5, -90.0]
    assert table.loc[0, "image"] == "x.jpg"


def test_given_poses_join_lines_as_the_table_merge_writes(
    tiled: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Several poses per block, given out of block order: metadata.csv from the joined lines
    is the table merge's, byte for byte (and every other file too)."""
    import hashlib
    import shutil

    from bearing_data.build import pipeline

    pixels = [(420.5, 450.0, 0.0), (200.0, 210.0, 300.0), (450.0, 200.0, 0.0),
              (210.0, 230.0, 90.0), (300.0, 300.0, 15.0), (250.0, 520.0, 270.0),
              (200.0, 450.0, 0.0)]  # fmt: skip
    rows = []
    for k, (u, v, h) in enumerate(pixels):
        lon, lat = _lonlat(tiled, u, v)
        rows.append({"image": f"p{k}.jpg", "lon": lon, "lat": lat, "heading": h})
    poses = _write(tmp_path / "flight.csv", rows)
    out = {}
    for way in ("lines", "table"):
        if way == "table":
            monkeypatch.setattr(pipeline, "_other_rows", lambda _path, _ids: True)
        root = tmp_path / way
        shutil.copytree(tiled, root)
        sample_dataset(root, poses=poses)
        out[way] = {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
                    for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip
    assert len(pd.read_csv(tmp_path / "lines" / "metadata.csv")) == len(pixels)
    assert out["lines"] == out["table"]
