"""Navigation routes: generation inside a map's navigable area, and the route files.

Two file formats are read:

* **bearing-data routes** (:func:`routes_to_geojson`, written by
  :func:`~bearing_data.evaluation.reports.write_routes`; ``schemas/routes.schema.json``): a GeoJSON
  FeatureCollection, one LineString Feature per route with WGS84 ``[lng, lat]`` coordinates;
  its properties carry ``route_id``, ``city_id``, pixel waypoints ``xy``, ``length_m`` and the
  generator's ``seed``. GIS tools open it as it is.
* **the reference route JSON** (CONVENTIONS section 8): an object keyed ``"0"``, ``"1"``, ...
  each ``{node_id, xy: [px, py], lnglat: [lng, lat], total_length}``, one route per file.

Generated routes are random walks between 10 and 13 waypoints whose legs turn by up to 135 deg,
with every waypoint inside the navigable area (the union of the blocks' sampling areas) and a
total geodesic length between 500 and 1200 m. On a split's ground (:mod:`.ground`: ``routes
--split``, ``benchmark``) every leg also stays, with a 20 m margin, on the split's blocks.
On a small map (the demo city is 512 m across,
448 m navigable) such a length only fits as a winding path: legs turn sharply and may cross.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import GridSpec
from bearing_data.seeds import route_rng
from bearing_data.sources.georef import Georeference

from .dataset import CityInfo, EvalDataset
from .ground import Ground

__all__ = [
    "ROUTE_COORDS",
    "Route",
    "generate_routes",
    "is_navigable",
    "read_routes",
    "route_length_m",
    "routes_to_geojson",
]

FloatArray = NDArray[np.float64]
#: What ``coords`` accepts: waypoints from lon/lat when they fall on the image, else pixels.
ROUTE_COORDS: tuple[str, ...] = ("auto", "lnglat", "xy")
RouteCoords = Literal["auto", "lnglat", "xy"]


@dataclass(frozen=True)
class Route:
    """A route on one city: waypoints in city pixels (N, 2), their lon/lat, geodesic length."""

    route_id: str
    city_id: str
    xy: FloatArray
    lnglat: FloatArray
    length_m: float
    seed: int | None = None
    source: str = "generated"
    notes: list[str] = field(default_factory=list)

    @property
    def n_waypoints(self) -> int:
        return int(self.xy.shape[0])


def route_length_m(georef: Georeference, xy: FloatArray) -> float:
    """Sum of geodesic leg lengths of a pixel polyline."""
    pts = np.asarray(xy, dtype=np.float64)
    if len(pts) < 2:
        return 0.0
    return float(georef.distances(pts[:-1], pts[1:]).sum())


def _route(
    info: CityInfo,
    route_id: str,
    pix: FloatArray,
    *,
    seed: int | None = None,
    source: str = "generated",
    notes: list[str] | None = None,
) -> Route:
    """A route of pixel waypoints on a city, with their lon/lat and geodesic length."""
    lon, lat = info.georef.pixel_to_lonlat(pix[:, 0], pix[:, 1])
    return Route(
        route_id=route_id,
        city_id=info.city_id,
        xy=pix,
        lnglat=np.column_stack([lon, lat]),
        length_m=route_length_m(info.georef, pix),
        seed=seed,
        source=source,
        notes=notes or [],
    )


def is_navigable(grid: GridSpec, x: float, y: float, margin: float = 0.0) -> bool:
    """Whether a pixel lies in some block's sampling area (shrunk by ``margin`` px)."""
    b = grid.nearest_block(x, y)
    x0, y0, x1, y1 = grid.sampling_window(b).bounds
    return x0 + margin <= x <= x1 - margin and y0 + margin <= y <= y1 - margin


def _navigable_bounds(grid: GridSpec) -> tuple[float, float, float, float]:
    blocks = grid.blocks()
    wins = [grid.sampling_window(b).bounds for b in (blocks[0], blocks[-1])]
    return wins[0][0], wins[0][1], wins[1][2], wins[1][3]


def _make_route(
    info: CityInfo,
    rng: np.random.Generator,
    *,
    min_length: float,
    max_length: float,
    min_waypoints: int,
    max_waypoints: int,
    min_leg_m: float,
    max_turn_deg: float,
    margin_px: float,
    ground: Ground | None = None,
) -> FloatArray | None:
    grid, geo = info.grid, info.georef
    x0, y0, x1, y1 = _navigable_bounds(grid)
    length = rng.uniform(min_length + 0.01 * (max_length - min_length), max_length * 0.995)
    most = min(max_waypoints, int(length // min_leg_m) + 1)
    if most < min_waypoints:
        return None
    n = int(rng.integers(min_waypoints, most + 1))
    weights = rng.uniform(0.75, 1.25, n - 1)
    legs = length * weights / weights.sum()
    if legs.min() < min_leg_m:
        return None
    for _ in range(100):
        if ground is None:
            start = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        else:
            start = ground.random_point(rng)
        if is_navigable(grid, float(start[0]), float(start[1]), margin=margin_px) and (
            ground is None or ground.contains(start[0], start[1])[0]
        ):
            break
    else:
        return None
    pts = [start]
    heading = rng.uniform(0.0, 360.0)
    for leg in legs:
        p = pts[-1]
        mx, my = geo.meters_per_pixel(float(p[0]), float(p[1]))
        for _ in range(60):
            h = heading + rng.uniform(-max_turn_deg, max_turn_deg)
            r = math.radians(h)
            q = p + np.array([math.sin(r) * leg / mx, -math.cos(r) * leg / my])
            if is_navigable(grid, float(q[0]), float(q[1]), margin=margin_px) and (
                ground is None or ground.segment(p, q)
            ):
                pts.append(q)
                heading = h
                break
        else:
            return None
    xy = np.array(pts)
    total = route_length_m(geo, xy)
    return xy if min_length <= total <= max_length else None


def generate_routes(
    ds: EvalDataset,
    city_id: str,
    n: int = 2,
    *,
    seed: int = 0,
    min_length: float = 500.0,
    max_length: float = 1200.0,
    min_waypoints: int = 10,
    max_waypoints: int = 13,
    min_leg_m: float = 30.0,
    max_turn_deg: float = 135.0,
    margin_px: float = 0.0,
    max_attempts: int = 2000,
    ground: Ground | None = None,
) -> list[Route]:
    """``n`` seeded routes on a city; route ``i`` depends only on (seed, city, i) (and the
    ground). With ``ground`` (:func:`~.ground.split_ground`) every point of every route, and
    its margin, has its nearest block on the ground: the waypoints and every leg, checked
    every 1/8 tile."""
    if n < 1:
        raise ParameterError(f"--n is {n}", "ask for at least one route")
    if not 0 < min_length <= max_length:
        raise ParameterError("route lengths need 0 < min_length <= max_length")
    if not 2 <= min_waypoints <= max_waypoints:
        raise ParameterError("waypoint counts need 2 <= min_waypoints <= max_waypoints")
    info = ds.city(city_id)
    routes: list[Route] = []
    for i in range(n):
        rng = route_rng(seed, city_id, i)
        for _ in range(max_attempts):
            xy = _make_route(
                info, rng, min_length=min_length, max_length=max_length,
                min_waypoints=min_waypoints, max_waypoints=max_waypoints, min_leg_m=min_leg_m,
                max_turn_deg=max_turn_deg, margin_px=margin_px, ground=ground,
            )  # fmt: skip
            if xy is not None:
                break
        else:
            where = "" if ground is None else f"'s {int(ground.allowed.sum())} split blocks"
            raise DatasetError(
                f"could not fit a {min_length:.0f}-{max_length:.0f} m route with "
                f"{min_waypoints}-{max_waypoints} waypoints into city '{city_id}'{where}",
                "lower --min-length or use a larger map (or a split with more ground)",
            )
        routes.append(_route(info, f"{city_id}_r{i:02d}", xy, seed=seed))
    return routes


# ----------------------------------------------------------------------------- files
def routes_to_geojson(routes: list[Route]) -> dict[str, Any]:
    """A GeoJSON FeatureCollection (``schemas/routes.schema.json``)."""
    return {
        "type": "FeatureCollection",
        "schema_version": "1.0",
        "features": [
            {
                "type": "Feature",
                "geometry": {
                    "type": "LineString",
                    "coordinates": [[float(a), float(b)] for a, b in r.lnglat],
                },
                "properties": {
                    "route_id": r.route_id,
                    "city_id": r.city_id,
                    "xy": [[float(a), float(b)] for a, b in r.xy],
                    "n_waypoints": r.n_waypoints,
                    "length_m": r.length_m,
                    "seed": r.seed,
                    "source": r.source,
                },
            }
            for r in routes
        ],
    }


def _inside(info: CityInfo, xy: FloatArray) -> bool:
    w, h = info.grid.width, info.grid.height
    return bool(np.all((xy[:, 0] >= 0) & (xy[:, 0] <= w) & (xy[:, 1] >= 0) & (xy[:, 1] <= h)))


def _resolve_xy(
    info: CityInfo,
    xy: FloatArray | None,
    lnglat: FloatArray | None,
    coords: RouteCoords,
    where: str,
) -> tuple[FloatArray, str]:
    """Pixel waypoints from lon/lat (through the city's georeference) or from pixel xy."""
    from_ll = None
    if lnglat is not None and coords in ("auto", "lnglat"):
        px, py = info.georef.lonlat_to_pixel(lnglat[:, 0], lnglat[:, 1])
        from_ll = np.column_stack([px, py])
        if coords == "lnglat" or _inside(info, from_ll):
            return from_ll, "lnglat"
    if xy is not None and coords in ("auto", "xy") and (coords == "xy" or _inside(info, xy)):
        return xy, "xy"
    raise DatasetError(
        f"route '{where}' does not lie on city '{info.city_id}' "
        f"({info.grid.width}x{info.grid.height} px) by its lnglat or its xy",
        "check --city, or choose the coordinates with --coords xy|lnglat",
    )


def read_routes(
    path: Path,
    ds: EvalDataset,
    city_id: str | None = None,
    *,
    coords: str = "auto",
) -> list[Route]:
    """Routes from a bearing-data GeoJSON or a reference route JSON (needs ``city_id``).

    Waypoints come from lon/lat through the city's georeference when they fall on the image
    (robust to crops), else from pixel ``xy`` (e.g. a reference route on a synthetic
    stand-in city); ``coords`` forces one.
    """
    if coords not in ROUTE_COORDS:
        raise ParameterError(f"--coords '{coords}' is unknown", "use auto, lnglat or xy")
    mode = cast(RouteCoords, coords)
    if not path.is_file():
        raise DatasetError(
            f"routes file '{path}' is missing", "make one with 'bearing-data routes'"
        )
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"routes file '{path}' is not JSON: {exc}") from exc
    if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
        return _read_geojson(doc, ds, city_id, mode, path)
    if isinstance(doc, dict) and doc and all(str(k).isdigit() for k in doc):
        return [_read_reference(doc, ds, city_id, mode, path)]
    raise DatasetError(
        f"routes file '{path}' is neither a bearing-data GeoJSON nor a reference route JSON",
        "see schemas/routes.schema.json and CONVENTIONS section 8",
    )


def _read_geojson(
    doc: dict[str, Any],
    ds: EvalDataset,
    city_id: str | None,
    coords: RouteCoords,
    path: Path,
) -> list[Route]:
    routes = []
    for i, feat in enumerate(doc.get("features", [])):
        props = feat.get("properties") or {}
        cid = str(props.get("city_id") or city_id or "")
        if not cid:
            raise DatasetError(f"route {i} of '{path}' has no city_id", "pass --city ID")
        if city_id is not None and cid != city_id:
            continue
        info = ds.city(cid)
        geom = feat.get("geometry") or {}
        ll = np.asarray(geom.get("coordinates"), float) if geom.get("coordinates") else None
        xy = np.asarray(props["xy"], float) if props.get("xy") else None
        rid = str(props.get("route_id", f"{cid}_r{i:02d}"))
        pix, used = _resolve_xy(info, xy, ll, coords, rid)
        routes.append(
            _route(info, rid, pix, seed=props.get("seed"), source=f"{path.name} ({used})")
        )
    if not routes:
        raise DatasetError(f"routes file '{path}' has no route for city '{city_id}'")
    return routes


def _read_reference(
    doc: dict[str, Any],
    ds: EvalDataset,
    city_id: str | None,
    coords: RouteCoords,
    path: Path,
) -> Route:
    if city_id is None:
        ids = ds.city_ids
        if len(ids) != 1:
            raise ParameterError(
                f"reference route '{path.name}' does not say its city", "pass --city ID"
            )
        city_id = ids[0]
    info = ds.city(city_id)
    nodes = [doc[k] for k in sorted(doc, key=int)]
    try:
        xy = np.array([n["xy"] for n in nodes], float)
        ll = (
            np.array([n["lnglat"] for n in nodes], float)
            if all("lnglat" in n for n in nodes)
            else None
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"reference route '{path}' has a malformed node: {exc}") from exc
    pix, used = _resolve_xy(info, xy, ll, coords, path.stem)
    route = _route(info, path.stem, pix, source=f"{path.name} (reference, {used})")
    stated = [float(n["total_length"]) for n in nodes if n.get("total_length") is not None]
    length = route.length_m
    if stated and abs(max(stated) - length) > 0.05 * length:
        route.notes.append(
            f"file states total_length {max(stated):.1f} m, waypoints give {length:.1f} m"
        )
    return route
