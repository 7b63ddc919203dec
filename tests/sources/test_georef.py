"""Georeference: round trips below 1e-6 px, convergence, true distances, reference sidecar."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from pyproj import Proj, Transformer

from bearing_data.sources.city import load_city
from bearing_data.sources.georef import Georeference, utm_crs_for
from bearing_data.sources.reference import (
    parse_reference_name,
    reference_name,
    resolution_tag,
    sidecar_from_georeference,
)

TOKYO = (139.69289911300856, 35.67091338738739)


def utm_georef(
    size: int = 4096, gsd: float = 0.25, center: tuple[float, float] = TOKYO
) -> Georeference:
    crs = utm_crs_for(*center)
    e, n = Transformer.from_crs(4326, crs, always_xy=True).transform(*center)
    return Georeference(
        crs, Affine(gsd, 0, e - size / 2 * gsd, 0, -gsd, n + size / 2 * gsd), size, size
    )


@pytest.fixture(scope="module")
def utm_tif(tmp_path_factory: pytest.TempPathFactory) -> Path:
    g = utm_georef(512)
    path = tmp_path_factory.mktemp("geo") / "city.tif"
    with rasterio.open(path, "w", driver="GTiff", width=512, height=512, count=3, dtype="uint8",
                       crs=g.crs.to_wkt(), transform=g.transform) as ds:  # fmt: skip
        ds.write(np.full((3, 512, 512), 90, np.uint8))
    return path


@pytest.fixture(scope="module")
def reference_jpeg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("ref")
    g = Georeference.from_reference_grid(TOKYO[1], TOKYO[0], 2.2e-6, 2.7e-6, 512, 512)
    stem = reference_name(TOKYO[1], TOKYO[0], 1791.95, 128, 128)
    path = folder / f"{stem}.jpg"
    Image.fromarray(np.full((512, 512, 3), 120, np.uint8)).save(path)
    path.with_suffix(".json").write_text(json.dumps(sidecar_from_georeference(g, path.name)))
    return path


def test_utm_geotiff_round_trip(utm_tif: Path) -> None:
    city = load_city(utm_tif, "34bc")
    xs, ys = np.random.default_rng(1).uniform(0, 512, (2, 1000))
    lon, lat = city.georef.pixel_to_lonlat(xs, ys)
    x2, y2 = city.georef.lonlat_to_pixel(lon, lat)
    assert np.abs(x2 - xs).max() < 1e-6 and np.abs(y2 - ys).max() < 1e-6
    lon0, lat0 = city.georef.center_lonlat
    assert lon0 == pytest.approx(TOKYO[0], abs=1e-9) and lat0 == pytest.approx(TOKYO[1], abs=1e-9)


def test_reference_jpeg_round_trip_and_formula(reference_jpeg: Path) -> None:
    city = load_city(reference_jpeg, "34bc")
    side = json.loads(reference_jpeg.with_suffix(".json").read_text())
    xs, ys = np.random.default_rng(2).uniform(0, 512, (2, 1000))
    lon, lat = city.georef.pixel_to_lonlat(xs, ys)
    np.testing.assert_allclose(
        lon, side["lng"] + (xs - 256) * side["lng_per_pixel"], rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        lat, side["lat"] - (ys - 256) * side["lat_per_pixel"], rtol=0, atol=1e-12
    )
    x2, y2 = city.georef.lonlat_to_pixel(lon, lat)
    assert np.abs(x2 - xs).max() < 1e-6 and np.abs(y2 - ys).max() < 1e-6
    assert city.alt == pytest.approx(0.0)


def test_reference_name_without_sidecar(tmp_path: Path) -> None:
    stem = "35.67091338738739_139.69289911300856_1791.95_1024_1024_4326_city"
    path = tmp_path / f"{stem}.jpg"
    Image.fromarray(np.zeros((4096, 4096, 3), np.uint8) + 100).save(path, quality=50)
    city = load_city(path, "34bc")
    # the reference's 111,000 m per degree grid: true metres differ by 0.04 % (north) and 0.4 %
    # (east) at 35.7 N (CONVENTIONS section 1; tests/sources/test_sources_reference.py)
    assert city.georef.distance((0, 2048), (4096, 2048)) == pytest.approx(1024, rel=5e-3)
    assert city.georef.distance((2048, 0), (2048, 4096)) == pytest.approx(1024, rel=1e-3)
    assert city.alt == 1791.95
    assert parse_reference_name(path) is not None


def test_meridian_convergence_matches_pyproj_factors() -> None:
    g = utm_georef()
    factors = Proj(g.crs).get_factors(*TOKYO)
    assert g.meridian_convergence(2048, 2048) == pytest.approx(
        factors.meridian_convergence, abs=1e-5
    )
    # Tokyo lies west of zone 54's central meridian (141 E): grid north is west of true north.
    assert g.meridian_convergence(2048, 2048) < 0
    ref = Georeference.from_reference_grid(35.0, 139.0, 1e-5, 1e-5, 100, 100)
    assert ref.meridian_convergence(50, 50) == pytest.approx(0.0, abs=1e-9)


def test_true_distances_include_scale_factor() -> None:
    g = utm_georef()
    k = Proj(g.crs).get_factors(*TOKYO).meridional_scale
    # 4096 px of 0.25 grid metres = 1024 grid metres = 1024 / k true metres.
    assert g.distance((0, 2048), (4096, 2048)) == pytest.approx(1024 / k, rel=1e-6)
    mx, my = g.meters_per_pixel()
    assert mx == pytest.approx(0.25 / k, rel=1e-6) and my == pytest.approx(0.25 / k, rel=1e-6)
    assert g.azimuth((2048, 2048), (2048, 1000)) == pytest.approx(
        g.meridian_convergence(2048, 1524) % 360, abs=1e-3
    )


def test_crop_keeps_ground_positions() -> None:
    g = utm_georef()
    c = g.cropped(100, 50, 1024, 1024)
    lon1, lat1 = g.pixel_to_lonlat(110.25, 60.5)
    lon2, lat2 = c.pixel_to_lonlat(10.25, 10.5)
    assert (float(lon1), float(lat1)) == (float(lon2), float(lat2))


def test_resolution_tags() -> None:
    assert resolution_tag(0.25, 4096) == "254k"
    assert resolution_tag(0.125, 4096) == "124k"
    assert resolution_tag(0.5, 4096) == "504k"
    assert resolution_tag(1.0, 4096) == "1m4k"
    assert resolution_tag(0.25, 2048) == "252k"


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-170, 170), st.floats(-75, 80), st.floats(0.1, 2.0),
    st.floats(0, 4096), st.floats(0, 4096),
)  # fmt: skip
def test_pixel_lonlat_round_trip_anywhere(
    lon: float, lat: float, gsd: float, x: float, y: float
) -> None:
    g = utm_georef(4096, gsd, (lon, lat))
    lo, la = g.pixel_to_lonlat(x, y)
    x2, y2 = g.lonlat_to_pixel(lo, la)
    assert abs(float(x2) - x) < 1e-6 and abs(float(y2) - y) < 1e-6
