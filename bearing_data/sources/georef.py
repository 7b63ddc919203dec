"""Georeference of a city image: pixel <-> CRS <-> WGS84, true distances, azimuths, convergence.

One object serves both inputs the toolkit accepts: a GeoTIFF (any CRS plus an affine transform)
and the reference layout (a JPEG whose sidecar gives a linear lon/lat grid, i.e. EPSG:4326 with
``lng = lng0 + (x - W/2) * lng_per_pixel`` and ``lat = lat0 - (y - H/2) * lat_per_pixel``).
Pixel coordinates are continuous, with pixel corners on integers (see :mod:`bearing_data.geometry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from affine import Affine
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Geod, Transformer

from bearing_data.errors import GeoreferenceError

__all__ = ["WGS84", "Georeference", "normalize_lon", "north_up_flips", "utm_crs_for"]

FloatArray = NDArray[np.float64]
WGS84 = CRS.from_epsg(4326)
_GEOD = Geod(ellps="WGS84")


def normalize_lon(lon: ArrayLike) -> FloatArray:
    """Longitudes wrapped into [-180, 180); values already inside are returned bit for bit."""
    lo = np.asarray(lon, float)
    outside = (lo < -180.0) | (lo >= 180.0)
    return np.where(outside, (lo + 180.0) % 360.0 - 180.0, lo) if outside.any() else lo


def north_up_flips(transform: Affine) -> tuple[bool, bool]:
    """(flip rows, flip columns) that turn a mirrored geotransform into a north-up one.

    Row 0 must be the north edge (``e < 0``) and column 0 the west edge (``a > 0``); a rotated
    transform is only flipped (rows) when it mirrors, i.e. its determinant is positive.
    """
    a, b, _, d, e, _ = tuple(transform)[:6]
    if b == 0 and d == 0:
        return e > 0, a < 0
    return transform.determinant > 0, False


def utm_crs_for(lon: float, lat: float) -> CRS:
    """The WGS84 / UTM zone CRS that contains a lon/lat (north or south)."""
    if not (-180.0 <= lon <= 180.0 and -80.0 <= lat <= 84.0):
        raise GeoreferenceError(
            f"no UTM zone for lon {lon}, lat {lat}",
            "give a centre with lon in [-180, 180] and lat in [-80, 84]",
        )
    zone = min(int((lon + 180.0) // 6.0) + 1, 60)
    return CRS.from_epsg((32600 if lat >= 0 else 32700) + zone)


@dataclass(frozen=True)
class Georeference:
    """Affine pixel -> CRS mapping of a ``width`` x ``height`` image, plus the CRS itself."""

    crs: CRS
    transform: Affine
    width: int
    height: int

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise GeoreferenceError(f"invalid image size {self.width}x{self.height}")
        if not all(math.isfinite(c) for c in tuple(self.transform)[:6]):
            raise GeoreferenceError("the geotransform has non-finite coefficients")
        if abs(self.transform.determinant) < 1e-18:
            raise GeoreferenceError(
                "the geotransform is degenerate (zero pixel size)",
                "fix the image's georeference or pass a sidecar JSON",
            )

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_reference_grid(
        cls,
        lat0: float,
        lng0: float,
        lat_per_pixel: float,
        lng_per_pixel: float,
        width: int,
        height: int,
    ) -> Georeference:
        """The reference layout's linear lon/lat grid centred on (lat0, lng0)."""
        tf = Affine(
            lng_per_pixel, 0.0, lng0 - width / 2 * lng_per_pixel,
            0.0, -lat_per_pixel, lat0 + height / 2 * lat_per_pixel,
        )  # fmt: skip
        return cls(WGS84, tf, width, height)

    @classmethod
    def north_up_utm(
        cls, width: int, height: int, gsd: float, center: tuple[float, float]
    ) -> Georeference:
        """North-up grid of ``gsd`` grid metres per pixel in the UTM zone of ``center`` (lon, lat),
        centred there."""
        lon, lat = center
        crs = utm_crs_for(lon, lat)
        east, north = Transformer.from_crs(WGS84, crs, always_xy=True).transform(lon, lat)
        tf = Affine(gsd, 0.0, east - width / 2 * gsd, 0.0, -gsd, north + height / 2 * gsd)
        return cls(crs, tf, width, height)

    def flipped(self, rows: bool, cols: bool) -> Georeference:
        """Georeference of this image with its rows and/or columns reversed."""
        tf = self.transform
        if rows:
            tf = tf @ Affine(1.0, 0.0, 0.0, 0.0, -1.0, float(self.height))
        if cols:
            tf = tf @ Affine(-1.0, 0.0, float(self.width), 0.0, 1.0, 0.0)
        return Georeference(self.crs, tf, self.width, self.height)

    def cropped(self, col_off: int, row_off: int, width: int, height: int) -> Georeference:
        """Georeference of a sub-window of this image."""
        return Georeference(
            self.crs, self.transform @ Affine.translation(col_off, row_off), width, height
        )

    # ----------------------------------------------------------------- conversions
    @property
    def is_geographic(self) -> bool:
        return bool(self.crs.is_geographic)

    @cached_property
    def _to_wgs84(self) -> Transformer:
        return Transformer.from_crs(self.crs, WGS84, always_xy=True)

    @cached_property
    def _from_wgs84(self) -> Transformer:
        return Transformer.from_crs(WGS84, self.crs, always_xy=True)

    def pixel_to_crs(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """CRS coordinates of continuous pixel coordinates."""
        a, b, c, d, e, f = tuple(self.transform)[:6]
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        return a * xa + b * ya + c, d * xa + e * ya + f

    def crs_to_pixel(self, cx: ArrayLike, cy: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Continuous pixel coordinates of CRS coordinates."""
        a, b, c, d, e, f = tuple(~self.transform)[:6]
        xa, ya = np.asarray(cx, float), np.asarray(cy, float)
        return a * xa + b * ya + c, d * xa + e * ya + f

    def pixel_to_lonlat(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """WGS84 (lon, lat) in degrees of pixel coordinates."""
        cx, cy = self.pixel_to_crs(x, y)
        if self.crs == WGS84:
            return normalize_lon(cx), cy
        lon, lat = self._to_wgs84.transform(cx, cy)
        return normalize_lon(lon), np.asarray(lat, float)

    def lonlat_to_pixel(self, lon: ArrayLike, lat: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Pixel coordinates of WGS84 (lon, lat) degrees (any longitude branch: on a lon/lat
        grid each is taken within 180 degrees of the image centre, across the antimeridian)."""
        if self.crs == WGS84:
            lo = np.asarray(lon, float)
            c_lon = float(self.pixel_to_crs(self.width / 2, self.height / 2)[0])
            off = lo - c_lon
            far = np.abs(off) > 180.0
            if far.any():
                lo = np.where(far, c_lon + (off + 180.0) % 360.0 - 180.0, lo)
            return self.crs_to_pixel(lo, lat)
        cx, cy = self._from_wgs84.transform(np.asarray(lon, float), np.asarray(lat, float))
        return self.crs_to_pixel(cx, cy)

    # ----------------------------------------------------------------- metric answers
    def distance(self, p1: tuple[float, float], p2: tuple[float, float]) -> float:
        """True geodesic distance in metres between two pixels."""
        return float(self.distances(np.array([p1]), np.array([p2]))[0])

    def distances(self, p1: ArrayLike, p2: ArrayLike) -> FloatArray:
        """Geodesic distances (metres) between two (N, 2) arrays of pixels."""
        a, b = np.atleast_2d(np.asarray(p1, float)), np.atleast_2d(np.asarray(p2, float))
        lon1, lat1 = self.pixel_to_lonlat(a[:, 0], a[:, 1])
        lon2, lat2 = self.pixel_to_lonlat(b[:, 0], b[:, 1])
        _, _, dist = _GEOD.inv(lon1, lat1, lon2, lat2)
        return np.asarray(dist, float)

    def azimuth(self, p1: tuple[float, float], p2: tuple[float, float]) -> float:
        """True azimuth (degrees clockwise from true north, [0, 360)) from pixel p1 to p2."""
        lon1, lat1 = self.pixel_to_lonlat(p1[0], p1[1])
        lon2, lat2 = self.pixel_to_lonlat(p2[0], p2[1])
        az, _, _ = _GEOD.inv(lon1, lat1, lon2, lat2)
        return float(az) % 360.0

    def up_azimuth(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """True azimuth of the image's "up" direction (grid north for north-up images), degrees.

        This is the meridian convergence of the image grid, measured clockwise from true north
        (plus any rotation in the geotransform), so ``true_heading = heading + up_azimuth``.
        """
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        step = 0.5
        lon1, lat1 = self.pixel_to_lonlat(xa, ya + step)
        lon2, lat2 = self.pixel_to_lonlat(xa, ya - step)
        az, _, _ = _GEOD.inv(lon1, lat1, lon2, lat2)
        out = np.asarray(az, float)
        return np.where(out > 180.0, out - 360.0, out)

    def meridian_convergence(self, x: float, y: float) -> float:
        """Angle from true north to the image's up direction (degrees, clockwise positive)."""
        return float(self.up_azimuth(x, y))

    def meters_per_pixel(
        self, x: float | None = None, y: float | None = None
    ) -> tuple[float, float]:
        """True ground length (metres) of one pixel step along x and along y at a pixel."""
        px = self.width / 2 if x is None else x
        py = self.height / 2 if y is None else y
        d = self.distances(
            np.array([[px - 0.5, py], [px, py - 0.5]]), np.array([[px + 0.5, py], [px, py + 0.5]])
        )
        return float(d[0]), float(d[1])

    def meters_per_degree(self, lon: ArrayLike, lat: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Metres per degree of longitude and of latitude at WGS84 points (vectorised)."""
        lo, la = np.asarray(lon, float), np.asarray(lat, float)
        d = 1e-4
        _, _, dlon = _GEOD.inv(lo - d / 2, la, lo + d / 2, la)
        _, _, dlat = _GEOD.inv(lo, la - d / 2, lo, la + d / 2)
        return np.asarray(dlon, float) / d, np.asarray(dlat, float) / d

    @property
    def gsd(self) -> float:
        """Nominal ground sampling distance (metres per pixel) at the image centre."""
        mx, my = self.meters_per_pixel()
        return (mx + my) / 2

    @property
    def center_lonlat(self) -> tuple[float, float]:
        lon, lat = self.pixel_to_lonlat(self.width / 2, self.height / 2)
        return float(lon), float(lat)

    def to_record(self) -> dict[str, Any]:
        """JSON-serialisable description (CRS as WKT and EPSG, GDAL-order geotransform)."""
        return {
            "crs_wkt": self.crs.to_wkt(),
            "crs_epsg": self.crs.to_epsg(),
            "geotransform": list(self.transform.to_gdal()),
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> Georeference:
        """Inverse of :meth:`to_record`."""
        try:
            return cls(
                CRS.from_wkt(record["crs_wkt"]),
                Affine.from_gdal(*record["geotransform"]),
                int(record["width"]),
                int(record["height"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise GeoreferenceError(f"invalid georeference record: {exc}") from exc
