"""A file city put onto a metric grid, end to end: recipe keys, --gsd levels, the city record,
block centres against pyproj, the camera height following the ground size of a patch."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rasterio
import yaml
from affine import Affine
from pyproj import Transformer
from rasterio.warp import reproject

from bearing_data.build import build_recipe_file
from bearing_data.errors import RecipeError
from bearing_data.export import export_reference
from bearing_data.schemas import validator
from bearing_data.validation import check_dataset

TOKYO = (139.69, 35.67)


def merc_image(path: Path, n: int = 1500, px: float = 0.6) -> None:
    """A smooth 3-band uint8 GeoTIFF in EPSG:3857 centred on Tokyo."""
    x, y = Transformer.from_crs(4326, 3857, always_xy=True).transform(*TOKYO)
    rows, cols = np.mgrid[0:n, 0:n].astype(float)
    data = np.stack([128 + 100 * np.sin(cols / (9 + b) + rows / (13 + 2 * b)) for b in range(3)])
    tf = Affine(px, 0.0, x - n / 2 * px, 0.0, -px, y + n / 2 * px)
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=3, dtype="uint8",
                       crs="EPSG:3857", transform=tf) as ds:  # fmt: skip
        ds.write(data.astype(np.uint8))


def write_recipe(tmp: Path, **city: object) -> Path:
    merc_image(tmp / "merc.tif")
    recipe = {
        "name": "warped",
        "sampling": {"per_block": 1},
        "cities": [{"id": "mc1", "image": "merc.tif", **city}],
    }
    path = tmp / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path


@pytest.fixture(scope="module")
def levels(tmp_path_factory: pytest.TempPathFactory) -> dict[float, Path]:
    tmp = tmp_path_factory.mktemp("warped")
    recipe = write_recipe(tmp, aoi={"center": list(TOKYO), "size_m": 256}, gsd=0.5)
    out = {0.5: tmp / "l05"}
    build_recipe_file(recipe, out[0.5])
    out[1.0] = tmp / "l10"
    build_recipe_file(recipe, out[1.0], gsd=1.0)  # --gsd overrides the recipe
    return out


def test_city_record_and_pixels(levels: dict[float, Path]) -> None:
    root = levels[0.5]
    record = json.loads((root / "cities/mc1/city.json").read_text())
    assert list(validator("city").iter_errors(record)) == []
    target = record["target"]
    assert target["crs"] == "EPSG:32654" and target["gsd"] == 0.5
    assert target["resampling"] == "average" and record["width"] == 512
    assert "/" not in target["files"][0]["name"]
    with rasterio.open(root / "cities/mc1/rsi.tif") as ds:
        stored = ds.read()
        assert tuple(ds.transform)[:6] == tuple(target["grid"]["transform"])
    ref = np.zeros_like(stored)
    with rasterio.open(root.parent / "merc.tif") as src:
        reproject(src.read(), ref, src_transform=src.transform, src_crs=src.crs,
                  dst_transform=Affine(*target["grid"]["transform"]), dst_crs=target["crs"],
                  resampling=rasterio.enums.Resampling.average)  # fmt: skip
    assert np.abs(stored.astype(int) - ref).mean() <= 2.0


def test_levels_validate(levels: dict[float, Path]) -> None:
    for root in levels.values():
        report = check_dataset(root)
        assert report.ok, report.findings


def test_block_centres_are_pyprojs(levels: dict[float, Path]) -> None:
    for root in levels.values():
        record = json.loads((root / "cities/mc1/city.json").read_text())
        a, _, c, _, e, f = record["target"]["grid"]["transform"]
        blocks = pd.read_csv(root / "blocks.csv")
        x, y = a * blocks["cx"].to_numpy() + c, e * blocks["cy"].to_numpy() + f
        lon, lat = Transformer.from_crs(record["target"]["crs"], 4326, always_xy=True).transform(
            x, y
        )
        np.testing.assert_allclose(blocks["center_lon"], lon, atol=1e-9)
        np.testing.assert_allclose(blocks["center_lat"], lat, atol=1e-9)


def test_gsd_level_and_camera_height(levels: dict[float, Path]) -> None:
    fine, coarse = (json.loads((levels[g] / "cities/mc1/city.json").read_text()) for g in levels)
    assert coarse["target"]["gsd"] == 1.0 and coarse["width"] == 512  # 256 m rounds up to 2 tiles
    assert fine["center_lonlat"] == pytest.approx(coarse["center_lonlat"], abs=1e-9)
    heights = []
    for root in levels.values():
        sample = next((root / "sat/mc1").rglob("*.json"))
        doc = json.loads(sample.read_text())
        heights.append(doc["camera"]["height_above_ground_m"] / doc["meters_per_pixel"])
    assert heights[0] == pytest.approx(heights[1], rel=1e-9)  # height scales with metres per px


def test_bad_recipe_values(tmp_path: Path) -> None:
    with pytest.raises(RecipeError, match="gsd"):
        build_recipe_file(write_recipe(tmp_path, gsd=0), tmp_path / "out")
    bad = {"method": "fixed", "min": 5, "max": 1}
    recipe = write_recipe(tmp_path, scale=bad)
    with pytest.raises(RecipeError, match="min < max"):
        build_recipe_file(recipe, tmp_path / "out")
    with pytest.raises(RecipeError, match="--gsd -1"):
        build_recipe_file(write_recipe(tmp_path), tmp_path / "out", gsd=-1.0)
    assert not (tmp_path / "out").exists()


def lons_in(doc: object, key: str = "") -> list[float]:
    """Every longitude in a JSON document: 'lon'/'lng'/'*_lon' values, the first of each
    '*lonlat' pair and the second of each '*_mid' [lat, lng] pair (not metres per degree)."""
    if isinstance(doc, dict):
        return [v for k, d in doc.items() if k != "meters_per_degree" for v in lons_in(d, k)]
    if isinstance(doc, list) and key.endswith(("lonlat", "_mid")):
        pairs = doc if doc and isinstance(doc[0], list) else [doc]
        return [float(p[1 if key.endswith("_mid") else 0]) for p in pairs]
    if isinstance(doc, list):
        return [v for d in doc for v in lons_in(d, key)]
    if key in ("lon", "lng") or key.endswith("_lon"):
        return [float(doc)]  # type: ignore[arg-type]
    return []


@pytest.fixture(scope="module")
def dateline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two cities of one uint16 UTM 60 S scene centred on the antimeridian at 17 S: one west of
    it, one east (dark ground west, bright ground east, so their own percentiles differ)."""
    tmp = tmp_path_factory.mktemp("dateline")
    x, y = Transformer.from_crs(4326, 32760, always_xy=True).transform(180.0, -17.0)
    w, h = 1100, 560
    rows, cols = np.mgrid[0:h, 0:w].astype(float)
    base = np.where(cols < w / 2, 1500.0, 7000.0)
    data = np.stack([base + 800 * np.sin(cols / (9 + b) + rows / (13 + 2 * b)) for b in range(3)])
    tf = Affine(0.5, 0.0, x - w / 4, 0.0, -0.5, y + h / 4)
    with rasterio.open(tmp / "dl.tif", "w", driver="GTiff", width=w, height=h, count=3,
                       dtype="uint16", crs="EPSG:32760", transform=tf) as ds:  # fmt: skip
        ds.write(data.astype(np.uint16))
    cities = [{"id": i, "image": "dl.tif", "aoi": {"center": [lon, -17.0], "size_m": 256},
               "gsd": 0.5} for i, lon in (("dw1", 179.999), ("de1", -179.999))]  # fmt: skip
    recipe = {"name": "dateline", "sampling": {"per_block": 2}, "cities": cities}
    (tmp / "recipe.yaml").write_text(yaml.safe_dump(recipe))
    build_recipe_file(tmp / "recipe.yaml", tmp / "ds")
    return tmp


def test_antimeridian_longitudes_written_in_range(dateline: Path) -> None:
    root = dateline / "ds"
    assert check_dataset(root).ok
    records = {c: json.loads((root / f"cities/{c}/city.json").read_text()) for c in ("dw1", "de1")}
    assert records["dw1"]["target"]["crs"] == "EPSG:32760"  # the UTM zone of each centre
    assert records["de1"]["target"]["crs"] == "EPSG:32701"
    export_reference(root, dateline / "ref", paths="relative")
    found: list[float] = []
    for folder in (root, dateline / "ref"):
        for path in folder.rglob("*.json"):
            found += lons_in(json.loads(path.read_text()))
        for path in folder.rglob("*.csv"):
            table = pd.read_csv(path)
            found += [v for c in table.columns if "lon" in c for v in table[c]]
    lons = np.array(found)
    assert lons.size > 40 and ((lons >= -180.0) & (lons < 180.0)).all()
    assert (lons > 179.99).any() and (lons < -179.99).any()
    blocks = pd.read_csv(root / "blocks.csv")
    for city, record in records.items():
        a, _, c, _, e, f = record["target"]["grid"]["transform"]
        row = blocks[blocks["city_id"] == city]
        x, y = a * row["cx"].to_numpy() + c, e * row["cy"].to_numpy() + f
        t = Transformer.from_crs(record["target"]["crs"], 4326, always_xy=True)
        lon, lat = t.transform(x, y)
        np.testing.assert_allclose(row["center_lon"], lon, atol=1e-9)
        np.testing.assert_allclose(row["center_lat"], lat, atol=1e-9)


def test_percentiles_once_per_source(dateline: Path) -> None:
    ranges = [
        json.loads((dateline / f"ds/cities/{c}/city.json").read_text())["target"]["scale"]
        for c in ("dw1", "de1")
    ]
    assert ranges[0] == ranges[1] and ranges[0]["low"] == 2.0
    with rasterio.open(dateline / "dl.tif") as ds:
        whole = ds.read().reshape(3, -1).astype(float)
        west = ds.read(window=((0, 560), (0, 550))).reshape(3, -1).astype(float)
    for band, west_band, (lo, hi) in zip(whole, west, ranges[0]["ranges"], strict=True):
        elo, ehi = np.percentile(band, [2, 98])  # the whole scene, not one city's part
        assert abs(lo - elo) < 0.01 * (ehi - elo) and abs(hi - ehi) < 0.01 * (ehi - elo)
        assert hi > np.percentile(west_band, 98) + 1000  # not the west city's own
