"""sources.cities: a large source's valid area tiled into AOIs, windows with nodata skipped."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine
from pyproj import CRS, Transformer
from rasterio.windows import from_bounds

from bearing_data.errors import GeoreferenceError, ParameterError
from bearing_data.recipes import load_recipe
from bearing_data.schemas import validator
from bearing_data.sources.cities import (
    CELLS,
    Tiling,
    city_id,
    plan_cities,
    window_lattice,
    write_cities_recipe,
)

UTM = "EPSG:32654"
X0, Y0 = 380000.0, 3950000.0  # north-west corner of the test sources (Tokyo, UTM 54N)


def write_source(
    path: Path, *, nodata_cols: int = 0, width: int = 2048, height: int = 1024, gsd: float = 0.5
) -> Path:
    """An RGB uint8 GeoTIFF in UTM 54N whose first ``nodata_cols`` columns are nodata (0)."""
    rgb = np.random.default_rng(1).integers(1, 255, (3, height, width), dtype=np.uint8)
    rgb[:, :, :nodata_cols] = 0
    with rasterio.open(path, "w", driver="GTiff", width=width, height=height, count=3,
                       dtype="uint8", crs=UTM, transform=Affine(gsd, 0, X0, 0, -gsd, Y0),
                       nodata=0) as ds:  # fmt: skip
        ds.write(rgb)
    return path


def test_window_lattice_is_whole_windows_centred_in_the_bounds() -> None:
    t = window_lattice((0.0, 0.0, 3500.0, 2100.0), 1000.0, CRS.from_string(UTM))
    assert (t.rows, t.cols) == (2, 3)
    assert (t.x0, t.y0) == (250.0, 2050.0)
    assert t.centre(0, 0) == (750.0, 1550.0) and t.centre(1, 2) == (2750.0, 550.0)


def test_window_lattice_with_overlap_steps_by_the_side_less_the_overlap() -> None:
    t = window_lattice((0.0, 0.0, 3500.0, 2100.0), 1000.0, CRS.from_string(UTM), overlap=0.25)
    # columns start at 0, 750, 1500, 2250 (the last ends at 3250 <= 3500), rows at 0, 750
    assert (t.rows, t.cols) == (2, 4) and t.step_m == 750.0
    assert (t.x0, t.y0) == (125.0, 2100.0 - 175.0)
    assert t.centre(0, 3) == (125.0 + 2250.0 + 500.0, 1925.0 - 500.0)


def test_window_lattice_refuses_a_source_smaller_than_a_city() -> None:
    with pytest.raises(GeoreferenceError, match="smaller than one city"):
        window_lattice((0.0, 0.0, 900.0, 2000.0), 1000.0, CRS.from_string(UTM))
    with pytest.raises(ParameterError, match=r"not in \[0, 1\)"):
        window_lattice((0.0, 0.0, 9000.0, 2000.0), 1000.0, CRS.from_string(UTM), overlap=1.0)


def test_windows_over_the_nodata_half_are_skipped(tmp_path: Path) -> None:
    src = write_source(tmp_path / "half.tif", nodata_cols=1000)  # the west 500 m nodata
    plan = plan_cities((src,), 128.0, 0.25)
    tiling, kept = plan.tiling, plan.windows
    assert (tiling.rows, tiling.cols) == (4, 8)
    assert sorted({w.col for w in kept}) == [4, 5, 6, 7] and len(kept) == 16
    to_ll = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    for w in kept:  # the centre is the window's UTM centre, converted by pyproj
        lon, lat = to_ll.transform(X0 + (w.col + 0.5) * 128.0, Y0 - (w.row + 0.5) * 128.0)
        assert w.center_lonlat == pytest.approx((lon, lat), abs=1e-9)
        assert w.nodata_fraction == 0.0


def test_a_partly_nodata_window_is_kept_only_under_max_nodata(tmp_path: Path) -> None:
    src = write_source(tmp_path / "part.tif", nodata_cols=64)  # a quarter of column 0 (32 m)
    strict = plan_cities((src,), 128.0, 0.25).windows
    assert {w.col for w in strict} == set(range(1, 8))
    loose = plan_cities((src,), 128.0, 0.25, max_nodata=0.3).windows
    first = [w for w in loose if w.col == 0]
    assert len(first) == 4
    # 32 m of 128 m is nodata; the estimate errs up (by at most ~2 cells of erosion), never down
    assert all(0.25 <= w.nodata_fraction <= 0.25 + 3 / CELLS for w in first)


def test_recipe_loads_back_with_relative_paths_and_valid_windows(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    src = write_source(tmp_path / "data" / "half.tif", nodata_cols=1000)
    out = tmp_path / "recipes" / "half.yaml"
    write_cities_recipe([src], out, size_m=128.0, gsd=0.25)
    validator("recipe").validate(yaml.safe_load(out.read_text()))
    recipe = load_recipe(out)  # schema-validated on load
    assert "image: ../data/half.tif" in out.read_text()
    ids = [c.id for c in recipe.cities]
    assert len(ids) == 16 and len(set(ids)) == 16
    to_utm = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    with rasterio.open(src) as ds:
        for c in recipe.cities:
            assert c.image == src.parent.parent / "recipes" / ".." / "data" / "half.tif"
            assert c.warp is not None and c.warp.grid.gsd == 0.25
            assert c.warp.grid.crs == UTM
            aoi = c.warp.grid.aoi
            assert aoi is not None and aoi.center is not None and aoi.size_m == (128.0, 128.0)
            x, y = to_utm.transform(*aoi.center)
            window = from_bounds(x - 64, y - 64, x + 64, y + 64, ds.transform).round_offsets()
            assert (ds.read_masks(1, window=window.round_lengths()) == 255).all()


def test_a_source_in_web_mercator_is_tiled_on_a_utm_grid(tmp_path: Path) -> None:
    t = Transformer.from_crs(UTM, "EPSG:3857", always_xy=True)
    mx, my = t.transform(X0, Y0)
    path = tmp_path / "merc.tif"
    with rasterio.open(path, "w", driver="GTiff", width=1260, height=1260, count=3,
                       dtype="uint8", crs="EPSG:3857",
                       transform=Affine(0.5, 0, mx, 0, -0.5, my)) as ds:  # fmt: skip
        ds.write(np.full((3, 1260, 1260), 90, np.uint8))
    plan = plan_cities((path,), 128.0, 0.25)  # 512 px: one block
    tiling, kept = plan.tiling, plan.windows
    assert tiling.crs.to_epsg() == 32654
    to_utm = Transformer.from_crs("EPSG:4326", tiling.crs, always_xy=True)
    xy = np.array([to_utm.transform(*w.center_lonlat) for w in kept])
    assert np.allclose(np.diff(np.unique(xy[:, 0].round(3))), 128.0)
    # no nodata, but the Mercator square is slightly rotated and shrunk in UTM: the windows
    # kept are exactly those whose four corners lie inside it (pyproj, independent of the mask)
    to_merc = Transformer.from_crs(tiling.crs, "EPSG:3857", always_xy=True)

    def inside(t: Tiling) -> list[tuple[int, int]]:
        out = []
        for r in range(t.rows):
            for c in range(t.cols):
                x, y = t.centre(r, c)
                corners = [
                    to_merc.transform(x + dx, y + dy) for dx in (-64, 64) for dy in (-64, 64)
                ]
                if all(mx < u < mx + 630 and my - 630 < v < my for u, v in corners):
                    out.append((r, c))
        return out

    assert [(w.row, w.col) for w in kept] == inside(tiling) and len(kept) >= 9
    # the lattice that fills the bounds loses its edge ring to the slanted edges: not chosen
    bounds = Transformer.from_crs("EPSG:3857", tiling.crs, always_xy=True).transform_bounds(
        mx, my - 630, mx + 630, my, densify_pts=21
    )
    full = inside(window_lattice(bounds, 128.0, tiling.crs))  # 4 x 4 with 3.5 m margins
    assert (tiling.rows, tiling.cols) == (3, 3) and len(full) < len(kept)


def test_bad_options_are_refused(tmp_path: Path) -> None:
    src = write_source(tmp_path / "a.tif")
    with pytest.raises(ParameterError, match="geographic"):
        plan_cities((src,), 128.0, 0.25, crs="EPSG:4326")
    with pytest.raises(ParameterError, match=r"not in \[0, 1\]"):
        plan_cities((src,), 128.0, 0.25, max_nodata=1.5)
    with pytest.raises(ParameterError, match="--size-m 0 is not positive"):
        plan_cities((src,), 0.0, 0.25)
    with pytest.raises(ParameterError, match="--gsd -1 is not positive"):
        plan_cities((src,), 128.0, -1.0)
    with pytest.raises(GeoreferenceError, match="more than 0% nodata"):
        plan_cities((write_source(tmp_path / "b.tif", nodata_cols=2048),), 128.0, 0.25)
    assert city_id(0) == "c000" and city_id(36**3 - 1) == "czzz"
