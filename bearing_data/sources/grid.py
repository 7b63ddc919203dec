"""The target grid of a city put onto a metric grid: what the recipe asks (``aoi``, ``gsd``,
``crs``) and the north-up, square-pixel grid derived from it and the source's extent.

Pure: no pixels are read here. The grid is centred on the AOI centre (projected into the target
CRS) and its size is the AOI size in pixels rounded to whole tiles (nearest whole tile, at
least two tiles, a block); without an AOI the source's extent is used, rounded down to whole
tiles so the city stays inside the source. When the target CRS is the source's own with the
source's pixel size, the origin snaps to the source's pixel lattice (the read is then a copy).

Across the antimeridian: AOI longitudes are normalised to [-180, 180) and bounds whose west is
east of their east cross it (as in GeoJSON); bounds in a geographic CRS are unwrapped (east may
pass 180) so their centre, the UTM zone and the overlap tests see one continuous rectangle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from affine import Affine
from pyproj import CRS, Geod, Transformer
from pyproj.exceptions import CRSError

from bearing_data.errors import GeoreferenceError, ParameterError
from bearing_data.sources.georef import WGS84, Georeference, normalize_lon, utm_crs_for

__all__ = [
    "Aoi",
    "GridRequest",
    "SourceExtent",
    "TargetGrid",
    "aoi_side_px",
    "overlaps",
    "target_crs",
    "target_grid",
]

_GEOD = Geod(ellps="WGS84")
Bounds = tuple[float, float, float, float]


def _lon(value: float) -> float:
    return float(normalize_lon(value))


def _unwrapped(bounds: Bounds) -> Bounds:
    """Lon/lat bounds with east >= west: east + 360 when they cross the antimeridian."""
    w, s, e, n = bounds
    return (w, s, e + 360.0, n) if w > e else bounds


def _mid_lon(bounds: Bounds) -> float:
    """The centre longitude of lon/lat bounds (across the antimeridian too), in [-180, 180)."""
    w, _, e, _ = _unwrapped(bounds)
    return _lon((w + e) / 2)


@dataclass(frozen=True)
class Aoi:
    """The area of interest in WGS84: a centre and a size in metres, or lon/lat bounds."""

    center: tuple[float, float] | None = None
    size_m: tuple[float, float] | None = None
    bounds: Bounds | None = None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Aoi:
        """An AOI from the recipe's ``aoi:`` mapping (already schema-checked)."""
        if "bounds" in data:
            w, s, e, n = (float(v) for v in data["bounds"])
            w, e = _lon(w), _lon(e)  # west > east now: across the antimeridian
            if not (w != e and s < n):
                raise ParameterError(
                    f"aoi.bounds {data['bounds']} is empty (west = east or south >= north)",
                    "write aoi.bounds as [west, south, east, north] in degrees",
                )
            return cls(bounds=(w, s, e, n))
        size = data["size_m"]
        wh = (float(size), float(size)) if isinstance(size, (int, float)) else tuple(size)
        lon, lat = (float(v) for v in data["center"])
        return cls(center=(_lon(lon), lat), size_m=(float(wh[0]), float(wh[1])))

    def center_lonlat(self) -> tuple[float, float]:
        if self.center is not None:
            return self.center
        assert self.bounds is not None
        return _mid_lon(self.bounds), (self.bounds[1] + self.bounds[3]) / 2

    def to_record(self) -> dict[str, Any]:
        if self.bounds is not None:
            return {"bounds": list(self.bounds)}
        return {"center": list(self.center or ()), "size_m": list(self.size_m or ())}


@dataclass(frozen=True)
class GridRequest:
    """What the recipe asks of the target grid; None = derived (see :func:`target_grid`)."""

    aoi: Aoi | None = None
    gsd: float | None = None
    crs: str | None = None

    @property
    def crs_choice(self) -> str:
        """'utm' once gsd or aoi is set (unless crs says otherwise), else 'source'."""
        if self.crs is not None:
            return self.crs
        return "utm" if (self.gsd is not None or self.aoi is not None) else "source"


@dataclass(frozen=True)
class SourceExtent:
    """What the grid derivation needs of a source: its CRS, bounds in it, and its pixel grid
    (the first file's, for a mosaic)."""

    crs: CRS
    bounds: Bounds
    transform: Affine
    width: int
    height: int

    @property
    def ground_gsd(self) -> float:
        """Metres per pixel on the ground at the source centre (geodesic)."""
        return Georeference(self.crs, self.transform, self.width, self.height).gsd

    def bounds_in(self, crs: CRS) -> Bounds:
        """The source bounds in another CRS (edges densified; unwrapped in a geographic one)."""
        if crs == self.crs:
            return self.bounds
        t = Transformer.from_crs(self.crs, crs, always_xy=True)
        box: Bounds = tuple(t.transform_bounds(*self.bounds, densify_pts=21))  # type: ignore[assignment]
        return _unwrapped(box) if crs.is_geographic else box


@dataclass(frozen=True)
class TargetGrid:
    """A north-up grid of square pixels: CRS, affine transform, size in pixels."""

    crs: CRS
    transform: Affine
    width: int
    height: int

    @property
    def pixel_size(self) -> float:
        """Pixel side in CRS units (metres for UTM, degrees east for a geographic CRS)."""
        return float(self.transform.a)

    @property
    def bounds(self) -> Bounds:
        x0, y1 = self.transform.c, self.transform.f
        x1 = x0 + self.width * self.transform.a
        y0 = y1 + self.height * self.transform.e
        return x0, y0, x1, y1

    def georeference(self) -> Georeference:
        return Georeference(self.crs, self.transform, self.width, self.height)

    def to_record(self) -> dict[str, Any]:
        return {
            "crs": self.crs.to_string(),
            "transform": list(tuple(self.transform)[:6]),
            "width": self.width,
            "height": self.height,
        }


def target_crs(choice: str, center_lonlat: tuple[float, float], source_crs: CRS) -> CRS:
    """The CRS named by the recipe's ``crs``: 'utm' (zone of the centre), 'source' or EPSG."""
    if choice == "utm":
        return utm_crs_for(*center_lonlat)
    if choice == "source":
        return source_crs
    try:
        return CRS.from_user_input(choice)
    except CRSError as exc:
        raise ParameterError(
            f"crs '{choice}' is not a known CRS", "write crs as utm, source or EPSG:nnnn"
        ) from exc


def _tiles(n_px: float, tile: int, *, round_down: bool) -> int:
    """A pixel count rounded to whole tiles (nearest, or down), at least two tiles."""
    n = math.floor(n_px / tile + 1e-9) if round_down else math.floor(n_px / tile + 0.5)
    return max(n, 2) * tile


def aoi_side_px(size_m: float, gsd: float, tile_size: int) -> int:
    """The pixels an AOI side of ``size_m`` metres gets at ``gsd`` on a projected grid: the
    nearest whole number of tiles, at least two (a block)."""
    return _tiles(size_m / gsd, tile_size, round_down=False)


def overlaps(a: Bounds, b: Bounds, *, geographic: bool = False) -> bool:
    """Whether two (xmin, ymin, xmax, ymax) rectangles share an area (in a geographic CRS
    also with one of them a turn east or west: across the antimeridian)."""
    shifts = (0.0, 360.0, -360.0) if geographic else (0.0,)
    return any(a[0] < b[2] + k and b[0] + k < a[2] and a[1] < b[3] and b[1] < a[3] for k in shifts)


def target_grid(request: GridRequest, source: SourceExtent, tile_size: int) -> TargetGrid:
    """The city's grid from the recipe's request and the source's extent (see module doc)."""
    if request.gsd is not None and not request.gsd > 0:
        raise ParameterError(f"gsd {request.gsd} is not positive", "give gsd in metres, > 0")
    src_ll = source.bounds_in(WGS84)
    if source.crs.is_geographic:
        src_ll = _unwrapped(src_ll)
    if request.aoi is not None:
        center = request.aoi.center_lonlat()
    else:
        center = _mid_lon(src_ll), (src_ll[1] + src_ll[3]) / 2
    crs = target_crs(request.crs_choice, center, source.crs)
    same = crs == source.crs
    gsd_m = request.gsd if request.gsd is not None else source.ground_gsd
    if crs.is_geographic:
        # square on the ground at the centre: metres -> degrees along each axis
        lon, lat = center
        _, _, d_east = _GEOD.inv(lon - 0.5, lat, lon + 0.5, lat)
        _, _, d_north = _GEOD.inv(lon, lat - 0.5, lon, lat + 0.5)
        px, py = gsd_m / d_east, gsd_m / d_north
    elif request.gsd is None and same:  # the source's pixel sides (rotated or mirrored too)
        a, b, _, d, e, _ = tuple(source.transform)[:6]
        px, py = math.hypot(a, d), math.hypot(b, e)
    else:
        px = py = gsd_m
    to_crs = Transformer.from_crs(WGS84, crs, always_xy=True)
    aoi = request.aoi
    if aoi is not None and aoi.bounds is not None:
        x0, y0, x1, y1 = to_crs.transform_bounds(*aoi.bounds, densify_pts=21)
        if crs.is_geographic:
            x0, y0, x1, y1 = _unwrapped((x0, y0, x1, y1))
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        w_px, h_px, down = (x1 - x0) / px, (y1 - y0) / py, False
    elif aoi is not None:
        cx, cy = to_crs.transform(*aoi.center_lonlat())
        assert aoi.size_m is not None
        w_px, h_px, down = aoi.size_m[0] / gsd_m, aoi.size_m[1] / gsd_m, False
    else:
        x0, y0, x1, y1 = source.bounds_in(crs)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        w_px, h_px, down = (x1 - x0) / px, (y1 - y0) / py, True
    if down and min(w_px, h_px) < 2 * tile_size:
        raise ParameterError(
            f"the source is {w_px:.0f}x{h_px:.0f} px at {gsd_m:g} m per pixel, smaller than one "
            f"block ({2 * tile_size}x{2 * tile_size} px)",
            "use a smaller gsd or tile_size, or give an aoi",
        )
    width, height = (
        _tiles(w_px, tile_size, round_down=down),
        _tiles(h_px, tile_size, round_down=down),
    )
    ox, oy = cx - width / 2 * px, cy + height / 2 * py
    t = source.transform
    if same and (t.b, t.d) == (0, 0) and (t.a, -t.e) == (px, py):
        ox = t.c + round((ox - t.c) / px) * px  # onto the source's pixel lattice
        oy = t.f - round((t.f - oy) / py) * py
    grid = TargetGrid(crs, Affine(px, 0.0, ox, 0.0, -py, oy), width, height)
    if not overlaps(grid.bounds, source.bounds_in(crs), geographic=crs.is_geographic):
        raise GeoreferenceError(
            f"the AOI (centre lon {center[0]:.6f}, lat {center[1]:.6f}) lies outside the source "
            f"(lon {_lon(src_ll[0]):.6f}..{_lon(src_ll[2]):.6f}, "
            f"lat {src_ll[1]:.6f}..{src_ll[3]:.6f})",
            "move aoi inside the image, or give the image that covers it",
        )
    return grid
