"""The Bearing-Naver navigation loop (CONVENTIONS section 8) and its metrics SR@20, SPL, NE.

State per step i: the *real* position r_i and heading (where the UAV is), and the *nominal*
position n_i (where it believes it is). Each step:

1. stop when the view at r_i is off the map (more than ``max_outside`` of the UVP footprint
   outside the image);
2. take the block whose centre is nearest n_i and render the UVP at r_i with the real heading
   (the satellite-view crop, the rendered UAV view of :class:`UavViewRenderer`, or any
   :class:`ViewRenderer`);
3. predict (p_i, h_i) with the localizer;
4. a waypoint is reached when r_i or p_i is within ``threshold_m`` of it (several may be passed
   at once); reaching the last one is success;
5. stop at the step limit (``step_limit_factor`` x route length / step);
6. command the grid azimuth a_i from p_i to the current waypoint and move one step:
   r_{i+1} = r_i + s(real heading), n_{i+1} = p_i + s(a_i).

``heading_mode="reference"`` (the reference code's behaviour) sets the real heading to a_i:
heading estimates do not steer. ``"estimated"`` turns by a_i minus the *believed* heading (the
prediction, or the dead-reckoned heading for localizers without one), so a heading error
rotates the real step; ``heading_drift_deg`` adds Gaussian yaw drift per step.

Metrics (paper): SR@20 = % of routes whose final waypoint is reached; SPL = mean of
S_i l_i / max(p_i, l_i) (l: route length, p: flown length), in %; NE = mean distance from the
final real position to the goal, metres.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.build.rendering import extract_patch, outside_fraction
from bearing_data.errors import ParameterError
from bearing_data.geometry import Window, angle_difference, patch_corners, vector_to_heading
from bearing_data.io.manifest import read_manifest
from bearing_data.recipes import UavSpec
from bearing_data.seeds import city_key
from bearing_data.uav import (
    UavCamera,
    ViewParams,
    draw_view_params,
    ground_height,
    render_view,
)
from bearing_data.uav.spec import dataset_spec

from .dataset import EvalDataset
from .localizer import NO_IMAGE, ImageBGR, Localizer, Pose
from .routes import Route

__all__ = [
    "STEP_COLUMNS",
    "NavigationConfig",
    "NavigationReport",
    "RouteResult",
    "SatelliteViewRenderer",
    "UavViewRenderer",
    "ViewRenderer",
    "fly_route",
    "make_renderer",
    "navigate",
    "navigation_summary",
]

#: Columns of the per-step records (``steps.csv``), in order.
STEP_COLUMNS: tuple[str, ...] = (
    "route_id", "step", "target_waypoint", "real_x", "real_y", "real_lon", "real_lat",
    "nominal_x", "nominal_y", "pred_x", "pred_y", "pred_lon", "pred_lat", "block_x", "block_y",
    "block_row", "block_col", "real_heading_deg", "pred_heading_deg", "command_azimuth_deg",
    "loc_error_m", "heading_error_deg", "dist_to_waypoint_m", "dist_to_goal_m",
    "reached_waypoints", "localizer_failed", "event",
)  # fmt: skip


class ViewRenderer(Protocol):
    """Renders the UAV's view (BGR) at a real pose of a city."""

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        """The view centred at (u, v) whose "up" points along the heading."""
        ...


class SatelliteViewRenderer:
    """The satellite-view crop at any pose (what the dataset's satellite samples are)."""

    def __init__(self, ds: EvalDataset, patch_size: int | None = None) -> None:
        self.ds = ds
        self.patch_size = patch_size

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        size = self.patch_size or self.ds.patch_size(city_id)
        return extract_patch(self.ds.city_image(city_id).bgr, u, v, heading_deg, size)


#: Spawn-key word of the navigation views' seeds (apart from the dataset's own UVP seeds).
NAV_UAV_STREAM = 0x4E415600


class UavViewRenderer:
    """The rendered UAV view (UVP) at any pose: bearing_data.uav's camera and ray caster.

    The camera is the dataset's: the recipe's ``uav`` settings (manifest, else the defaults:
    height, tilt range, photometric gap, haze, shadows), ``patch_size`` pixels with the nadir
    footprint of the satellite-view patch, looking forward along the heading at (u, v), the
    ground height from the DSM under the footprint. Per view, the nine values of
    :func:`~bearing_data.uav.draw_view_params` (tilt, photometric, shadow) are drawn from
    ``numpy.random.SeedSequence(seed, spawn_key=(city_key, 0x4E415600, u, v, heading))``
    (u, v, heading in hundredths of a pixel / degree): one draw per step, the same view for
    the same pose whatever the route, method or order. ``tilt_deg`` fixes the tilt instead of
    drawing it from the recipe's range. ``seed`` defaults to the recipe's seed.
    """

    def __init__(
        self,
        ds: EvalDataset,
        spec: UavSpec | None = None,
        *,
        tilt_deg: float | None = None,
        seed: int | None = None,
        patch_size: int | None = None,
    ) -> None:
        self.ds = ds
        self.spec = spec or dataset_spec(ds.root)
        self.tilt_deg = tilt_deg
        if seed is None:
            recipe = read_manifest(ds.root).get("recipe", {})
            seed = int(recipe.get("seed", 0) or 0)
        self.seed = seed
        self.patch_size = patch_size
        self._dsm_max: dict[str, float] = {}

    def camera(self, city_id: str, u: float, v: float, heading_deg: float) -> UavCamera:
        """The camera of the view at a pose, with its drawn (or fixed) tilt."""
        return self._camera_and_params(city_id, u, v, heading_deg)[0]

    def _camera_and_params(
        self, city_id: str, u: float, v: float, heading_deg: float
    ) -> tuple[UavCamera, ViewParams]:
        size = self.patch_size or self.ds.patch_size(city_id)
        key = [round(c * 100) % 2**32 for c in (u, v, heading_deg % 360.0)]
        seq = np.random.SeedSequence(self.seed, spawn_key=(city_key(city_id), NAV_UAV_STREAM, *key))
        params = draw_view_params(np.random.default_rng(seq), self.spec)
        if self.tilt_deg is not None:
            params = replace(params, tilt_deg=float(self.tilt_deg))
        city = self.ds.city_image(city_id)
        gsd = self.ds.city(city_id).gsd_m
        ground = ground_height(city.dsm, patch_corners(u, v, size, heading_deg))
        height = self.spec.height_for(size * gsd)
        cam = UavCamera(u, v, gsd, size, heading_deg, params.tilt_deg, height, ground)
        return cam, params

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        cam, params = self._camera_and_params(city_id, u, v, heading_deg)
        city = self.ds.city_image(city_id)
        if city_id not in self._dsm_max:
            self._dsm_max[city_id] = float(city.dsm.max()) if city.dsm is not None else 0.0
        return render_view(
            city.bgr, city.dsm, cam, params, self.spec, dsm_max=self._dsm_max[city_id]
        )


def make_renderer(ds: EvalDataset, view: str = "sat", **kwargs: Any) -> ViewRenderer:
    """The renderer of a query view: ``sat`` (:class:`SatelliteViewRenderer`) or ``uav``
    (:class:`UavViewRenderer`; ``kwargs`` go to it, e.g. ``tilt_deg``)."""
    from .dataset import query_column

    query_column(view)  # checks the name
    if view == "uav":
        return UavViewRenderer(ds, **kwargs)
    return SatelliteViewRenderer(ds)


@dataclass(frozen=True)
class NavigationConfig:
    """Parameters of the loop (paper: 25 m steps, 20 m threshold)."""

    step_m: float = 25.0
    threshold_m: float = 20.0
    step_limit_factor: float = 3.0
    max_outside: float = 0.5
    heading_mode: Literal["reference", "estimated"] = "reference"
    heading_drift_deg: float = 0.0
    start_heading_deg: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.step_m <= 0 or self.threshold_m <= 0 or self.step_limit_factor <= 0:
            raise ParameterError("step, threshold and step-limit factor must be positive")
        if self.heading_mode not in ("reference", "estimated"):
            raise ParameterError(
                f"heading mode '{self.heading_mode}' is unknown", "use reference or estimated"
            )
        if not 0 < self.max_outside <= 1:
            raise ParameterError("max_outside must be in (0, 1]")


@dataclass
class RouteResult:
    """One flown route: outcome, lengths, metrics and the per-step records."""

    route: Route
    success: bool
    stop_reason: str
    steps: int
    flown_m: float
    ne_m: float
    spl: float
    waypoints_reached: int
    path: NDArray[np.float64]
    predicted: NDArray[np.float64]
    records: pd.DataFrame
    localizer_failures: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "route_id": self.route.route_id,
            "city_id": self.route.city_id,
            "n_waypoints": self.route.n_waypoints,
            "route_length_m": self.route.length_m,
            "success": self.success,
            "stop_reason": self.stop_reason,
            "steps": self.steps,
            "flown_m": self.flown_m,
            "ne_m": self.ne_m,
            "spl": self.spl,
            "waypoints_reached": self.waypoints_reached,
            "localizer_failures": self.localizer_failures,
        }


def _grid_azimuth(
    geo_mpp: tuple[float, float], a: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    """Compass bearing (clockwise from image up) from pixel a to pixel b, in ground metres."""
    mx, my = geo_mpp
    dx, dy = (b[0] - a[0]) * mx, (b[1] - a[1]) * my
    return math.degrees(math.atan2(dx, -dy)) % 360.0


def _step(
    mpp: Callable[[float, float], tuple[float, float]],
    p: NDArray[np.float64],
    heading: float,
    metres: float,
) -> NDArray[np.float64]:
    mx, my = mpp(float(p[0]), float(p[1]))
    r = math.radians(heading)
    step = np.array([math.sin(r) * metres / mx, -math.cos(r) * metres / my])
    return np.asarray(p + step, dtype=np.float64)


def fly_route(
    route: Route,
    localizer: Localizer,
    ds: EvalDataset,
    config: NavigationConfig | None = None,
    renderer: ViewRenderer | None = None,
) -> RouteResult:
    """Fly one route with a localizer; see the module docstring for the loop."""
    cfg = config or NavigationConfig()
    info = ds.city(route.city_id)
    geo, grid = info.georef, info.grid
    renderer = renderer or SatelliteViewRenderer(ds)
    size = ds.patch_size(route.city_id)
    image_win = Window(0, 0, grid.width, grid.height)
    rng = np.random.default_rng(cfg.seed)
    wps = route.xy
    goal = wps[-1]
    limit = max(1, math.ceil(cfg.step_limit_factor * route.length_m / cfg.step_m))

    def mpp(x: float, y: float) -> tuple[float, float]:
        return geo.meters_per_pixel(x, y)

    def dist(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        return float(geo.distances(np.asarray([a]), np.asarray([b]))[0])

    real = wps[0].astype(float).copy()
    nominal = real.copy()
    real_h = belief_h = cfg.start_heading_deg % 360.0
    target = 1
    step = 0
    path = [real.copy()]
    predicted: list[NDArray[np.float64]] = []
    rows: list[dict[str, Any]] = []
    failures = 0
    stop = "step-limit"
    while True:
        corners = patch_corners(float(real[0]), float(real[1]), size, real_h)
        if outside_fraction(corners, image_win, float(size * size)) > cfg.max_outside:
            stop = "left-map"
            break
        block = grid.nearest_block(float(nominal[0]), float(nominal[1]))
        truth = Pose(float(real[0]), float(real[1]), real_h) if localizer.uses_truth else None
        ctx = ds.block_context(route.city_id, block, with_tiles=localizer.uses_images, truth=truth)
        query = (
            renderer.render(route.city_id, float(real[0]), float(real[1]), real_h)
            if localizer.uses_images
            else NO_IMAGE
        )
        pred = localizer.predict(query, ctx)
        p = np.array(ctx.to_pixel(pred.x, pred.y))
        predicted.append(p)
        failed = bool(pred.extra.get("failed", False))
        failures += failed
        pred_h = float(vector_to_heading(pred.cos, pred.sin)) if pred.has_heading else math.nan
        reached: list[int] = []
        while target < len(wps) and (
            dist(real, wps[target]) <= cfg.threshold_m or dist(p, wps[target]) <= cfg.threshold_m
        ):
            reached.append(target)
            target += 1
        done = target >= len(wps)
        event = "goal" if done else ("step-limit" if step >= limit else "")
        command = math.nan
        if not done and step < limit:
            command = _grid_azimuth(mpp(float(p[0]), float(p[1])), p, wps[target])
        lon, lat = geo.pixel_to_lonlat(np.array([real[0], p[0]]), np.array([real[1], p[1]]))
        rows.append(
            {
                "route_id": route.route_id,
                "step": step,
                "target_waypoint": min(target, len(wps) - 1),
                "real_x": float(real[0]),
                "real_y": float(real[1]),
                "real_lon": float(lon[0]),
                "real_lat": float(lat[0]),
                "nominal_x": float(nominal[0]),
                "nominal_y": float(nominal[1]),
                "pred_x": float(p[0]),
                "pred_y": float(p[1]),
                "pred_lon": float(lon[1]),
                "pred_lat": float(lat[1]),
                "block_x": block.block_x,
                "block_y": block.block_y,
                "block_row": block.block_x,  # the reference code's names (CONVENTIONS 10)
                "block_col": block.block_y,
                "real_heading_deg": real_h,
                "pred_heading_deg": pred_h,
                "command_azimuth_deg": command,
                "loc_error_m": dist(real, p),
                "heading_error_deg": (
                    float(angle_difference(pred_h, real_h)) if pred.has_heading else math.nan
                ),
                "dist_to_waypoint_m": dist(real, wps[min(target, len(wps) - 1)]),
                "dist_to_goal_m": dist(real, goal),
                "reached_waypoints": ";".join(str(k) for k in reached),
                "localizer_failed": failed,
                "event": event,
            }
        )
        if done:
            stop = "goal"
            break
        if step >= limit:
            stop = "step-limit"
            break
        if cfg.heading_mode == "reference":
            new_real_h = command
        else:
            believed = pred_h if pred.has_heading else belief_h
            new_real_h = real_h + (command - believed)
            belief_h = command
        if cfg.heading_drift_deg > 0:
            new_real_h += float(rng.normal(0.0, cfg.heading_drift_deg))
        real_h = new_real_h % 360.0
        real = _step(mpp, real, real_h, cfg.step_m)
        nominal = _step(mpp, p, command, cfg.step_m)
        path.append(real.copy())
        step += 1
    path_arr = np.array(path)
    flown = float(geo.distances(path_arr[:-1], path_arr[1:]).sum()) if len(path_arr) > 1 else 0.0
    success = stop == "goal"
    ne = dist(path_arr[-1], goal)
    spl = (route.length_m / max(flown, route.length_m)) if success else 0.0
    if stop == "left-map":
        rows.append(
            {
                "route_id": route.route_id, "step": step, "target_waypoint": target,
                "real_x": float(real[0]), "real_y": float(real[1]), "event": "left-map",
            }
        )  # fmt: skip
    records = pd.DataFrame(rows, columns=list(STEP_COLUMNS))
    return RouteResult(
        route=route,
        success=success,
        stop_reason=stop,
        steps=step,
        flown_m=flown,
        ne_m=ne,
        spl=spl,
        waypoints_reached=target,
        path=path_arr,
        predicted=np.array(predicted) if predicted else np.zeros((0, 2)),
        records=records,
        localizer_failures=failures,
    )


def navigation_summary(results: Sequence[RouteResult]) -> dict[str, float | int]:
    """SR@20 (%), SPL (%), NE (m) over routes, plus counts."""
    if not results:
        raise ParameterError("no routes were flown")
    return {
        "n_routes": len(results),
        "sr": 100.0 * sum(r.success for r in results) / len(results),
        "spl": 100.0 * float(np.mean([r.spl for r in results])),
        "ne_m": float(np.mean([r.ne_m for r in results])),
        "steps": int(sum(r.steps for r in results)),
    }


@dataclass
class NavigationReport:
    """Results of flying routes with one localizer."""

    localizer: str
    dataset: str
    config: NavigationConfig
    results: list[RouteResult]
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def summary(self) -> dict[str, float | int]:
        return navigation_summary(self.results)

    def steps_frame(self) -> pd.DataFrame:
        """Per-step records of every route."""
        return pd.concat([r.records for r in self.results], ignore_index=True)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/evaluation.schema.json``, kind ``navigation``)."""
        from bearing_data import __version__

        c = self.config
        return {
            "schema_version": "1.0",
            "kind": "navigation",
            "bearing_data_version": __version__,
            "dataset": self.dataset,
            "localizer": self.localizer,
            "config": {
                "step_m": c.step_m,
                "threshold_m": c.threshold_m,
                "step_limit_factor": c.step_limit_factor,
                "max_outside": c.max_outside,
                "heading_mode": c.heading_mode,
                "heading_drift_deg": c.heading_drift_deg,
                "start_heading_deg": c.start_heading_deg,
                "seed": c.seed,
            },
            "overall": self.summary,
            "routes": [r.to_dict() for r in self.results],
            "seconds": self.seconds,
            "notes": self.notes,
        }

    def to_markdown(self) -> str:
        """Per-route table and the overall SR@20 / SPL / NE."""
        lines = [
            "| route | waypoints | length (m) | result | steps | flown (m) | SPL | NE (m) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in self.results:
            lines.append(
                f"| {r.route.route_id} | {r.waypoints_reached}/{r.route.n_waypoints} | "
                f"{r.route.length_m:.1f} | {r.stop_reason} | {r.steps} | {r.flown_m:.1f} | "
                f"{100 * r.spl:.2f} | {r.ne_m:.2f} |"
            )
        s = self.summary
        lines.append(
            f"\n**{self.localizer}**: SR@{self.config.threshold_m:.0f} {s['sr']:.2f} %, "
            f"SPL {s['spl']:.2f} %, NE {s['ne_m']:.2f} m over {s['n_routes']} routes"
        )
        return "\n".join(lines) + "\n"


def navigate(
    ds: EvalDataset,
    localizer: Localizer,
    routes: Sequence[Route],
    config: NavigationConfig | None = None,
    *,
    renderer: ViewRenderer | None = None,
    progress: Callable[[int], None] | None = None,
) -> NavigationReport:
    """Fly every route with one localizer."""
    cfg = config or NavigationConfig()
    t0 = time.perf_counter()
    results = []
    for route in routes:
        results.append(fly_route(route, localizer, ds, cfg, renderer))
        if progress:
            progress(1)
    return NavigationReport(
        localizer=localizer.name,
        dataset=str(ds.root),
        config=cfg,
        results=results,
        seconds=time.perf_counter() - t0,
    )
