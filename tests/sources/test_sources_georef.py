"""Longitudes are written in [-180, 180): an image across the antimeridian, in UTM zone 60 and on
a lon/lat grid, against pyproj (modulo 360)."""

from __future__ import annotations

import numpy as np
import pytest
from affine import Affine
from pyproj import CRS, Transformer

from bearing_data.sources.georef import WGS84, Georeference, normalize_lon

ZONE60 = CRS.from_epsg(32660)


def antimeridian_utm(width: int = 512, height: int = 512, gsd: float = 0.25) -> Georeference:
    """A north-up UTM zone 60 grid whose centre is on 180 degrees (at 10 N)."""
    east, north = Transformer.from_crs(WGS84, ZONE60, always_xy=True).transform(180.0, 10.0)
    tf = Affine(gsd, 0, east - width / 2 * gsd, 0, -gsd, north + height / 2 * gsd)
    return Georeference(ZONE60, tf, width, height)


def wrapped_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| modulo 360 (degrees)."""
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def test_utm_zone_60_across_180_gives_lon_in_range() -> None:
    g = antimeridian_utm()
    ys, xs = np.mgrid[0:513:16, 0:513:16].astype(float)
    lon, lat = g.pixel_to_lonlat(xs, ys)
    assert lon.min() >= -180.0 and lon.max() < 180.0
    assert (lon < 0).any() and (lon > 0).any()  # both sides of the antimeridian
    a, b, c, d, e, f = tuple(g.transform)[:6]
    plon, plat = Transformer.from_crs(ZONE60, "EPSG:4326", always_xy=True).transform(
        a * xs + b * ys + c, d * xs + e * ys + f
    )
    assert wrapped_difference(lon, plon).max() < 1e-12
    assert np.abs(lat - plat).max() < 1e-12
    # back to the same pixels from either branch of a longitude
    x2, y2 = g.lonlat_to_pixel(lon, lat)
    x3, _ = g.lonlat_to_pixel(lon + 360.0 * (lon < 0), lat)
    assert np.abs(x2 - xs).max() < 1e-6 and np.abs(y2 - ys).max() < 1e-6
    assert np.abs(x3 - xs).max() < 1e-6


def test_lonlat_grid_across_180() -> None:
    g = Georeference.from_reference_grid(-16.5, 179.9995, 2.25e-6, 2.35e-6, 512, 512)
    lon, _ = g.pixel_to_lonlat(np.array([0.0, 256.0, 512.0]), np.array([0.0, 0.0, 0.0]))
    assert lon.min() >= -180.0 and lon.max() < 180.0
    assert (
        wrapped_difference(lon, 179.9995 + (np.array([0, 256, 512]) - 256) * 2.35e-6).max() < 1e-9
    )
    x, _ = g.lonlat_to_pixel(lon, np.full(3, -16.5))
    assert x == pytest.approx([0.0, 256.0, 512.0], abs=1e-6)


def test_normalize_lon_keeps_values_in_range_bit_for_bit() -> None:
    inside = np.array([-180.0, -0.1, 0.0, 139.69289911300856, 179.99999999])
    assert normalize_lon(inside).tobytes() == inside.tobytes()
    out = normalize_lon(np.array([180.0, 180.0006, -180.5, 540.25]))
    assert out == pytest.approx([-180.0, -179.9994, 179.5, -179.75])
