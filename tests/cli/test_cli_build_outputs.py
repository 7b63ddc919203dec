"""`tile`, `sample` and `build` outputs reopened: tables, pixels, sample JSON, dry runs."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from PIL import Image

from tests.cli.cli_support import (
    invoke,
    ok,
)

COMMANDS = ("build", "tile", "sample", "synth")

PER_BLOCK = 5
JPEG_TOLERANCE = 3.0  # mean absolute difference, 0-255 scale


def read_csv(root: Path, name: str) -> pd.DataFrame:
    return pd.read_csv(root / name, dtype={"city_id": str})


def tile_pixels(root: Path, rel: str) -> np.ndarray:
    with Image.open(root / rel) as im:
        return np.asarray(im.convert("RGB")).astype(np.int16)


def mean_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


# ------------------------------------------------------------------ tile + sample
@pytest.fixture
def geotiff_dataset(
    tmp_path: Path, make_geotiff: Callable[..., np.ndarray]
) -> tuple[Path, np.ndarray]:
    """A 768 px GeoTIFF tiled (tile 256: 3x3 tiles, 2x2 blocks) and sampled, 5 per block."""
    image = tmp_path / "inputs" / "city.tif"
    image.parent.mkdir()
    pixels = make_geotiff(image, 768)
    root = tmp_path / "ds"
    ok("tile", image, "--out", root, "--city-id", "t1", "--tile-size", 256)
    ok("sample", root, "--per-block", PER_BLOCK, "--seed", 3)
    return root, pixels


def test_tile_then_sample_tables(geotiff_dataset: tuple[Path, np.ndarray]) -> None:
    root, _ = geotiff_dataset
    tiles = read_csv(root, "tiles.csv")
    blocks = read_csv(root, "blocks.csv")
    meta = read_csv(root, "metadata.csv")
    assert len(tiles) == 9
    assert sorted(zip(tiles["row"], tiles["col"], strict=True)) == [
        (r, c) for r in range(3) for c in range(3)
    ]
    assert len(blocks) == 4
    assert sorted(zip(blocks["block_x"], blocks["block_y"], strict=True)) == [
        (0, 0),
        (0, 1),
        (1, 0),
        (1, 1),
    ]
    np.testing.assert_allclose(blocks["cx"], 256 * (blocks["block_x"] + 1))
    np.testing.assert_allclose(blocks["cy"], 256 * (blocks["block_y"] + 1))
    assert len(meta) == 4 * PER_BLOCK
    assert meta["sample_id"].is_unique
    assert (meta.groupby(["block_x", "block_y"]).size() == PER_BLOCK).all()
    for col in ("x_norm", "y_norm"):
        assert meta[col].between(-1, 1).all()

    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["counts"] == {"tiles": 9, "blocks": 4, "metadata": 4 * PER_BLOCK}
    for rel, info in manifest["files"].items():
        assert (root / rel).stat().st_size == info["size"], rel
    assert not list(root.rglob(".bearing-staging-*"))


def test_tile_pixels_match_the_geotiff(geotiff_dataset: tuple[Path, np.ndarray]) -> None:
    root, pixels = geotiff_dataset
    tiles = read_csv(root, "tiles.csv")
    for t in tiles.itertuples():
        got = tile_pixels(root, t.path)
        assert got.shape == (256, 256, 3)
        want = pixels[t.y0 : t.y1, t.x0 : t.x1]
        assert mean_abs_diff(got, want) < JPEG_TOLERANCE, t.tile_id


def test_sample_json_matches_metadata(geotiff_dataset: tuple[Path, np.ndarray]) -> None:
    root, _ = geotiff_dataset
    meta = read_csv(root, "metadata.csv")
    for row in meta.itertuples():
        record = json.loads((root / row.json_path).read_text())
        assert record["sample_id"] == row.sample_id
        assert record["image_path"] == row.sat_path
        assert (record["block_x"], record["block_y"]) == (row.block_x, row.block_y)
        assert record["heading_deg"] == pytest.approx(row.heading_deg)
        assert record["labels"]["x_norm"] == pytest.approx(row.x_norm)
        for rel in (row.sat_path, row.p1_path, row.p2_path, row.p3_path, row.p4_path):
            assert (root / rel).is_file(), rel
        with Image.open(root / row.sat_path) as im:
            assert im.size == (256, 256)


def test_sample_is_reproducible(geotiff_dataset: tuple[Path, np.ndarray]) -> None:
    root, _ = geotiff_dataset
    first = read_csv(root, "metadata.csv")
    ok("sample", root, "--per-block", PER_BLOCK, "--seed", 3)
    again = read_csv(root, "metadata.csv")
    pd.testing.assert_frame_equal(first, again)


# ----------------------------------------------------------- reference layout input
def test_reference_jpeg_tiles_have_sidecar_lonlat(tmp_path: Path, reference_city: Any) -> None:
    root = tmp_path / "ds"
    ok("tile", reference_city.image, "--out", root, "--city-id", "34bc")
    sc = json.loads(reference_city.sidecar_path.read_text())
    w, h = sc["width_pixel"], sc["height_pixel"]
    tiles = read_csv(root, "tiles.csv")
    assert len(tiles) == (w // 256) * (h // 256)
    x = (tiles["x0"] + tiles["x1"]) / 2
    y = (tiles["y0"] + tiles["y1"]) / 2
    lng = sc["lng"] + (x - w / 2) * sc["lng_per_pixel"]
    lat = sc["lat"] - (y - h / 2) * sc["lat_per_pixel"]
    np.testing.assert_allclose(tiles["center_lon"], lng, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tiles["center_lat"], lat, rtol=0, atol=1e-9)
    # Corners follow the same formula (top-left corner of each tile).
    np.testing.assert_allclose(
        tiles["tl_lon"], sc["lng"] + (tiles["x0"] - w / 2) * sc["lng_per_pixel"], atol=1e-9
    )
    np.testing.assert_allclose(
        tiles["tl_lat"], sc["lat"] - (tiles["y0"] - h / 2) * sc["lat_per_pixel"], atol=1e-9
    )
    for t in tiles.itertuples():
        want = reference_city.rgb[t.y0 : t.y1, t.x0 : t.x1]
        assert mean_abs_diff(tile_pixels(root, t.path), want) < JPEG_TOLERANCE


# -------------------------------------------------------------------------- fit
def test_fit_crop_keeps_the_centred_512_px(
    tmp_path: Path, make_geotiff: Callable[..., np.ndarray]
) -> None:
    image = tmp_path / "city700.tif"
    pixels = make_geotiff(image, 700, seed=5)
    root = tmp_path / "ds"
    ok("tile", image, "--out", root, "--fit", "crop", "--city-id", "c7")
    tiles = read_csv(root, "tiles.csv")
    assert len(tiles) == 4
    assert sorted(zip(tiles["row"], tiles["col"], strict=True)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert len(read_csv(root, "blocks.csv")) == 1
    record = json.loads((root / "cities" / "c7" / "city.json").read_text())
    assert (record["width"], record["height"]) == (512, 512)
    off = (700 - 512) // 2
    assert record["crop_offset"] == [off, off]
    for t in tiles.itertuples():
        want = pixels[off + t.y0 : off + t.y1, off + t.x0 : off + t.x1]
        assert mean_abs_diff(tile_pixels(root, t.path), want) < JPEG_TOLERANCE


# ----------------------------------------------------------------------- nodata
def test_black_border_forces_redraws_and_no_nodata_in_patches(
    tmp_path: Path, make_reference_city: Callable[..., Any]
) -> None:
    ref = make_reference_city(tmp_path / "inputs", 768, frame=48, seed=2)
    root = tmp_path / "ds"
    ok("tile", ref.image, "--out", root, "--city-id", "bb1", "--black-border")
    record = json.loads((root / "cities" / "bb1" / "city.json").read_text())
    assert record["nodata_fraction"] > 0.1
    tiles = read_csv(root, "tiles.csv")
    assert (tiles["nodata_fraction"] > 0).any()

    result = ok("sample", root, "--per-block", 10, "--seed", 1)
    manifest = json.loads((root / "manifest.json").read_text())
    threshold = manifest["recipe"].get("nodata", {}).get("max_fraction", 0.0)
    city = manifest["cities"]["bb1"]
    meta = read_csv(root, "metadata.csv")
    draws = [json.loads((root / p).read_text())["draws"] for p in meta["json_path"]]
    assert city.get("redraws", 0) > 0 or max(draws) > 1
    assert city.get("redraws", 0) == sum(d - 1 for d in draws)
    assert "redrawn" in result.output
    assert len(meta) + city.get("dropped", 0) == 4 * 10
    assert (meta["nodata_fraction"] <= threshold + 1e-9).all()
    for p in meta["json_path"]:
        assert json.loads((root / p).read_text())["nodata_fraction"] <= threshold + 1e-9


def test_tile_gsd_puts_the_image_on_a_utm_grid(tmp_path: Path, make_geotiff: Any) -> None:
    image = tmp_path / "city.tif"
    make_geotiff(image, size=1024, gsd=0.25)
    ok("tile", image, "--out", tmp_path / "ds", "--gsd", 0.5)
    record = json.loads((tmp_path / "ds/cities/01bc/city.json").read_text())
    assert record["target"]["gsd"] == 0.5 and record["width"] == 512
    assert record["target"]["resampling"] == "average"


def test_tile_gsd_maps_a_16_bit_image_to_8_bits(tmp_path: Path) -> None:
    """The fix the 16-bit refusal names: ``tile --gsd`` reads through the warp, which scales
    by the 2nd and 98th percentiles of each band (the recipe's default for non-8-bit)."""
    import rasterio
    from affine import Affine

    rng = np.random.default_rng(5)
    pixels = (1000 + rng.integers(0, 3000, (3, 512, 512))).astype(np.uint16)
    image = tmp_path / "ortho16.tif"
    profile = {
        "driver": "GTiff",
        "width": 512,
        "height": 512,
        "count": 3,
        "dtype": "uint16",
        "crs": "EPSG:32654",
        "transform": Affine(0.25, 0, 380_000.0, 0, -0.25, 3_950_000.0),
    }
    with rasterio.open(image, "w", **profile) as ds:
        ds.write(pixels)
    ok("tile", image, "--out", tmp_path / "ds", "--gsd", 0.25)
    with rasterio.open(tmp_path / "ds/cities/01bc/rsi.tif") as ds:
        assert ds.dtypes[0] == "uint8" and (ds.width, ds.height) == (512, 512)
        band = ds.read(1)
    lo, hi = np.percentile(pixels[0], [2, 98])  # independent: numpy on the source itself
    share_low = float((pixels[0] <= lo).mean())
    assert abs(float((band == 0).mean()) - share_low) < 0.02  # the 2 % at or below lo -> 0
    assert abs(float((band == 255).mean()) - float((pixels[0] >= hi).mean())) < 0.02


def test_dry_run_prints_the_estimate_and_writes_nothing(tmp_path: Path) -> None:
    recipe = tmp_path / "r.yaml"
    recipe.write_text(
        yaml.safe_dump(
            {
                "name": "d",
                "sampling": {"per_block": 7},
                "cities": [{"id": "d1", "synthetic": {"size": 768}}],
            }
        )
    )
    out = tmp_path / "ds"
    line = ok("build", recipe, "--out", out, "--dry-run").stdout.strip()
    assert line.startswith("dry run: build would write") and "4 blocks x 7 poses" in line
    assert not out.exists()
    ok("build", recipe, "--out", out, "--workers", 1)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    line = ok("sample", out, "--per-block", 9, "--dry-run").stdout.strip()
    assert "4 blocks x 9 poses = 36 samples" in line
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_sidecar_fixture_is_valid(tmp_path: Path, make_reference_city: Callable[..., Any]) -> None:
    """The broken-sidecar cases start from a sidecar that works (so each edit is the cause)."""
    ref = make_reference_city(tmp_path / "inputs", 512)
    assert json.loads(ref.sidecar_path.read_text()) == ref.sidecar
    result = invoke("tile", ref.image, "--out", tmp_path / "out" / "ds")
    assert result.exit_code == 0, result.output
