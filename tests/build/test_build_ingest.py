"""A dataset built from a GeoTIFF across the antimeridian (UTM zone 60, with a DSM): every
longitude it writes is in [-180, 180) and equals pyproj's modulo 360, and it records its inputs
by name, size, sha256 and the path as the recipe writes it, never an absolute path."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import rasterio
from affine import Affine
from pyproj import Transformer

from bearing_data.build import build_recipe_file
from bearing_data.validation.check import check_dataset

ZONE60 = "EPSG:32660"
SIZE, GSD = 512, 0.25


def _write(path: Path, bands: np.ndarray, transform: Affine) -> None:
    with rasterio.open(path, "w", driver="GTiff", width=SIZE, height=SIZE, count=bands.shape[0],
                       dtype=bands.dtype.name, crs=ZONE60, transform=transform) as ds:  # fmt: skip
        ds.write(bands)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Affine]:
    base = tmp_path_factory.mktemp("antimeridian")
    east, north = Transformer.from_crs("EPSG:4326", ZONE60, always_xy=True).transform(180.0, 10.0)
    tf = Affine(GSD, 0, east - SIZE / 2 * GSD, 0, -GSD, north + SIZE / 2 * GSD)
    (base / "imagery").mkdir()
    rng = np.random.default_rng(3)
    _write(base / "imagery" / "fiji.tif", rng.integers(20, 230, (3, SIZE, SIZE), np.uint8), tf)
    _write(base / "imagery" / "fiji_dsm.tif", np.full((1, SIZE, SIZE), 5.0, np.float32), tf)
    (base / "recipes").mkdir()
    recipe = base / "recipes" / "fiji.yaml"
    recipe.write_text(
        "name: fiji\nseed: 2\nsampling: {per_block: 6}\n"
        "cities:\n  - id: fj01\n    image: ../imagery/fiji.tif\n    dsm: ../imagery/fiji_dsm.tif\n"
    )
    build_recipe_file(recipe, base / "out")
    return base, base / "out", tf


def test_no_file_holds_an_absolute_input_path(built: tuple[Path, Path, Affine]) -> None:
    base, root, _ = built
    files = [p for p in root.rglob("*") if p.is_file()]
    assert any(p.suffix == ".json" for p in files) and any(p.suffix == ".csv" for p in files)
    for p in files:
        assert str(base).encode() not in p.read_bytes(), p
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["recipe"]["cities"][0]["image"] == "../imagery/fiji.tif"


def test_city_record_names_its_inputs(built: tuple[Path, Path, Affine]) -> None:
    base, root, _ = built
    source = json.loads((root / "cities" / "fj01" / "city.json").read_text())["source"]
    for record, name in ((source, "fiji.tif"), (source["dsm"], "fiji_dsm.tif")):
        data = (base / "imagery" / name).read_bytes()
        assert record["path"] == f"../imagery/{name}"
        assert record["name"] == name
        assert record["size"] == len(data)
        assert record["sha256"] == hashlib.sha256(data).hexdigest()


def _lons(obj: Any, key: str = "") -> list[float]:
    """Every longitude in a sample JSON: values under keys naming lon (lists: [lon, lat]), not
    the metres per degree."""
    if isinstance(obj, dict):
        return [v for k, val in obj.items() if k != "meters_per_degree" for v in _lons(val, k)]
    if isinstance(obj, list) and "lonlat" in key:
        if obj and isinstance(obj[0], list):
            return [float(pt[0]) for pt in obj]
        return [float(obj[0])]
    if isinstance(obj, (int, float)) and key in ("lon", "lng"):
        return [float(obj)]
    return []


def _close_mod_360(lon: np.ndarray, expected: np.ndarray) -> bool:
    return bool(np.abs((lon - expected + 180.0) % 360.0 - 180.0).max() < 1e-9)


def test_every_written_longitude_is_in_range(built: tuple[Path, Path, Affine]) -> None:
    _, root, tf = built
    to_wgs = Transformer.from_crs(ZONE60, "EPSG:4326", always_xy=True)

    def pyproj_lon(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        a, b, c, d, e, f = tuple(tf)[:6]
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        east, north = a * xa + b * ya + c, d * xa + e * ya + f
        return np.asarray(to_wgs.transform(east, north)[0])

    meta = pd.read_csv(root / "metadata.csv")
    tiles = pd.read_csv(root / "tiles.csv")
    blocks = pd.read_csv(root / "blocks.csv")
    assert _close_mod_360(meta["lon"].to_numpy(), pyproj_lon(meta["u"], meta["v"]))
    tile_x, tile_y = (tiles["x0"] + tiles["x1"]) / 2, (tiles["y0"] + tiles["y1"]) / 2
    assert _close_mod_360(tiles["center_lon"].to_numpy(), pyproj_lon(tile_x, tile_y))
    assert _close_mod_360(blocks["center_lon"].to_numpy(), pyproj_lon(blocks["cx"], blocks["cy"]))
    city = json.loads((root / "cities" / "fj01" / "city.json").read_text())
    sidecar = json.loads((root / "cities" / "fj01" / "rsi.json").read_text())
    written = [
        *meta["lon"], *tiles.filter(like="_lon").to_numpy().ravel(), *blocks["center_lon"],
        city["center_lonlat"][0], sidecar["lng"],
        *(sidecar[k][1] for k in ("left_mid", "right_mid", "top_mid", "bottom_mid")),
    ]  # fmt: skip
    for rel in meta["json_path"]:
        written += _lons(json.loads((root / rel).read_text()))
    lons = np.array(written, float)
    assert lons.min() >= -180.0 and lons.max() < 180.0
    assert (lons < 0).any() and (lons > 0).any()  # the image does straddle 180 degrees
    assert _close_mod_360(np.array([city["center_lonlat"][0]]), pyproj_lon([SIZE / 2], [SIZE / 2]))
    assert 0 < sidecar["lng_per_pixel"] < 1e-5  # the span is measured across the antimeridian


def test_the_dataset_validates(built: tuple[Path, Path, Affine]) -> None:
    report = check_dataset(built[1])
    assert report.ok, [f.to_dict() for f in report.findings]
