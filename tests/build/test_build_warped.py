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
