"""cities: good input (the recipe loads back and builds) and bad input (one line, no file)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from PIL import Image

from bearing_data.recipes import load_recipe
from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    IMAGE_READ,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    inputs,
    ok,
    run_case,
)

COMMANDS = ("cities",)


def _source(path: Path, nodata_cols: int = 0) -> Path:
    """A 1024 x 512 px RGB GeoTIFF at 0.5 m in UTM 54N, its first columns nodata (0)."""
    rgb = np.random.default_rng(3).integers(1, 255, (3, 512, 1024), dtype=np.uint8)
    rgb[:, :, :nodata_cols] = 0
    with rasterio.open(path, "w", driver="GTiff", width=1024, height=512, count=3,
                       dtype="uint8", crs="EPSG:32654", nodata=0,
                       transform=Affine(0.5, 0, 380000, 0, -0.5, 3950000)) as ds:  # fmt: skip
        ds.write(rgb)
    return path


def test_cities_writes_a_recipe_that_builds(tmp_path: Path) -> None:
    src = _source(tmp_path / "ortho.tif", nodata_cols=500)  # 250 m: to 6 m of column 2
    out = tmp_path / "r" / "recipe.yaml"
    ok("cities", src, "--size-m", 128, "--gsd", 0.25, "--out", out)  # 512 px: one block
    recipe = load_recipe(out)
    assert [c.name for c in recipe.cities] == ["r0c2", "r0c3", "r1c2", "r1c3"]
    assert "image: ../ortho.tif" in out.read_text()
    with out.open("a") as f:  # a quick build: one pose per block
        f.write("sampling: {per_block: 1}\n")
    ok("build", out, "--out", tmp_path / "ds")
    assert sorted(p.name for p in (tmp_path / "ds" / "cities").iterdir()) == [
        c.id for c in recipe.cities
    ]


def test_cities_max_nodata_keeps_partial_windows(tmp_path: Path) -> None:
    src = _source(tmp_path / "ortho.tif", nodata_cols=64)  # 32 m of the first 128 m column
    out = tmp_path / "recipe.yaml"
    ok("cities", src, "--size-m", 128, "--out", out, "--max-nodata", 0.3)
    recipe = load_recipe(out)
    assert len(recipe.cities) == 8 and recipe.nodata.max_fraction == 0.3


def test_cities_size_rounds_to_whole_tiles(tmp_path: Path) -> None:
    src = _source(tmp_path / "ortho.tif")
    out = tmp_path / "recipe.yaml"
    result = ok("cities", src, "--size-m", 100, "--gsd", 0.5, "--tile-size", 128, "--out", out)
    side_px = max(2, round(100 / 0.5 / 128)) * 128  # nearest whole tiles, at least a block
    assert side_px == 256 and "cities are 128 m" in result.output
    recipe = load_recipe(out)
    assert recipe.grid.tile_size == 128
    assert {c.warp.grid.aoi.size_m for c in recipe.cities if c.warp and c.warp.grid.aoi} == {
        (128.0, 128.0)
    }


def _src(nodata_cols: int = 0) -> object:
    return lambda ctx: _source(inputs(ctx) / "ortho.tif", nodata_cols)


def _not_a_raster(ctx: Ctx) -> Path:
    path = inputs(ctx) / "notes.tif"
    path.write_text("not a raster")
    return path


def _png_without_georeference(ctx: Ctx) -> Path:
    path = inputs(ctx) / "photo.png"
    Image.new("RGB", (64, 64), (90, 90, 90)).save(path)
    return path


CASES = [
    Case(
        "cities-missing-file",
        argv("cities", at("none.tif"), "--out", at("r.yaml")),
        BAD_DATA,
        (*IMAGE_READ, "no such file"),
    ),
    Case(
        "cities-unreadable",
        argv("cities", _not_a_raster, "--out", at("r.yaml")),
        BAD_DATA,
        (*IMAGE_READ, "notes.tif"),
    ),
    Case(
        "cities-no-georeference",
        argv("cities", _png_without_georeference, "--out", at("r.yaml")),
        BAD_DATA,
        ("has no georeference",),
    ),
    Case(
        "cities-size-zero",
        argv("cities", _src(), "--size-m", 0, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--size-m 0", "> 0"),
    ),
    Case(
        "cities-size-negative",
        argv("cities", _src(), "--size-m", -5, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--size-m -5",),
    ),
    Case(
        "cities-overlap-1",
        argv("cities", _src(), "--overlap", 1, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--overlap 1", "[0, 1)"),
    ),
    Case(
        "cities-tile-size-small",
        argv("cities", _src(), "--tile-size", 64, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--tile-size 64",),
    ),
    Case(
        "cities-bad-name",
        argv("cities", _src(), "--size-m", 128, "--name", "a b", "--out", at("r.yaml")),
        BAD_USAGE,
        ("--name 'a b'",),
    ),
    Case(
        "cities-larger-than-source",
        argv("cities", _src(), "--size-m", 600, "--out", at("r.yaml")),
        BAD_DATA,
        ("smaller than one city",),
    ),
    Case(
        "cities-all-nodata",
        argv("cities", _src(1024), "--size-m", 128, "--out", at("r.yaml")),
        BAD_DATA,
        ("more than 0% nodata", "--max-nodata"),
    ),
    Case(
        "cities-gsd-zero",
        argv("cities", _src(), "--gsd", 0, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--gsd 0", "> 0"),
    ),
    Case(
        "cities-max-nodata-above-1",
        argv("cities", _src(), "--max-nodata", 2, "--out", at("r.yaml")),
        BAD_USAGE,
        ("--max-nodata 2",),
    ),
    Case(
        "cities-geographic-crs",
        argv("cities", _src(), "--crs", "EPSG:4326", "--out", at("r.yaml")),
        BAD_USAGE,
        ("geographic",),
    ),
    Case(
        "cities-out-not-yaml",
        argv("cities", _src(), "--size-m", 128, "--out", at("r.txt")),
        BAD_USAGE,
        ("not a .yaml file",),
    ),
    Case(
        "cities-out-is-folder",
        argv("cities", _src(), "--size-m", 128, "--out", inputs),
        BAD_DATA,
        ("is a folder",),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
