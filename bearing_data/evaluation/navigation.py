"""The Bearing-Naver navigation loop (CONVENTIONS section 8) and its metrics SR@20, SPL, NE.

State per step i: the *real* position r_i and heading (where the UAV is), and the *nominal*
position n_i (where it believes it is). Each step:

1. stop when the view at r_i is off the map (more than ``max_outside`` of the UVP footprint
   outside the image);
2. take the block whose centre is nearest n_i and render the UVP at r_i with the real heading
   (the satellite-view crop, the rendered UAV view, or any renderer: :mod:`.views`);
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
from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.build.rendering import outside_fraction
from bearing_data.errors import ParameterError
from bearing_data.geometry import Window, angle_difference, patch_corners, vector_to_heading
from bearing_data.progress import NULL_PROGRESS, Progress

from .bootstrap import REPLICATES, format_interval, intervals, resampling
from .dataset import EvalDataset
from .encoding import csv_text, json_text, report_header
from .localizer import NO_IMAGE, Localizer, Pose
from .routes import Route
from .views import SatelliteViewRenderer, ViewRenderer

__all__ = [
    "HEADING_MODES",
    "STEP_COLUMNS",
    "NavigationConfig",
    "NavigationReport",
    "RouteResult",
    "fly_route",
    "heading_mode",
    "navigate",
    "navigation_intervals",
    "navigation_summary",
]

#: Columns of the per-step records (``steps.csv``), in order, by what they describe; the
#: block is named twice (``block_row``/``block_col``: the reference code's names, CONVENTIONS
#: section 10).
STEP_COLUMNS: tuple[str, ...] = (
    *("route_id", "step", "target_waypoint"),
    *("real_x", "real_y", "real_lon", "real_lat", "nominal_x", "nominal_y"),
    *("pred_x", "pred_y", "pred_lon", "pred_lat"),
    *("block_x", "block_y", "block_row", "block_col"),
    *("real_heading_deg", "pred_heading_deg", "command_azimuth_deg"),
    *("loc_error_m", "heading_error_deg", "dist_to_waypoint_m", "dist_to_goal_m"),
    *("reached_waypoints", "localizer_failed", "event"),
)
#: How the UAV turns: exactly to the commanded azimuth, or by it minus its believed heading.
HEADING_MODES: tuple[str, ...] = ("reference", "estimated")
HeadingMode = Literal["reference", "estimated"]


def heading_mode(text: str) -> HeadingMode:
    """A ``--heading`` value checked against :data:`HEADING_MODES`."""
    if text not in HEADING_MODES:
        raise ParameterError(f"--heading '{text}' is unknown", "use reference or estimated")
    return cast(HeadingMode, text)


@dataclass(frozen=True)
class NavigationConfig:
    """Parameters of the loop (paper: 25 m steps, 20 m threshold)."""

    step_m: float = 25.0
    threshold_m: float = 20.0
    step_limit_factor: float = 3.0
    max_outside: float = 0.5
    heading_mode: HeadingMode = "reference"
    heading_drift_deg: float = 0.0
    start_heading_deg: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.step_m <= 0 or self.threshold_m <= 0 or self.step_limit_factor <= 0:
            raise ParameterError("step, threshold and step-limit factor must be positive")
        heading_mode(self.heading_mode)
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


def navigation_intervals(
    results: Sequence[RouteResult], *, seed: int = 0, replicates: int = REPLICATES
) -> dict[str, Any]:
    """95 % bootstrap intervals of SR, SPL (%) and NE (m), resampling routes."""
    res = resampling(
        [r.route.route_id for r in results], unit="route", seed=seed, stream="navigation",
        replicates=replicates,
    )  # fmt: skip
    columns: dict[str, tuple[Any, str]] = {
        "sr": (np.array([100.0 * r.success for r in results]), "mean"),
        "spl": (np.array([100.0 * r.spl for r in results]), "mean"),
        "ne_m": (np.array([r.ne_m for r in results]), "mean"),
    }
    return {**res.describe(), "metrics": intervals(columns, res)}


@dataclass
class NavigationReport:
    """Results of flying routes with one localizer."""

    localizer: str
    dataset: str
    config: NavigationConfig
    results: list[RouteResult]
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    bootstrap_seed: int = 0
    replicates: int = REPLICATES

    @property
    def summary(self) -> dict[str, float | int]:
        return navigation_summary(self.results)

    @property
    def intervals(self) -> dict[str, Any] | None:
        """Bootstrap intervals over routes (:func:`navigation_intervals`); None with
        ``replicates`` 0."""
        if not self.replicates:
            return None
        return navigation_intervals(
            self.results, seed=self.bootstrap_seed, replicates=self.replicates
        )

    def steps_frame(self) -> pd.DataFrame:
        """Per-step records of every route."""
        return pd.concat([r.records for r in self.results], ignore_index=True)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/evaluation.schema.json``, kind ``navigation``)."""
        c = self.config
        return {
            **report_header("navigation", self.dataset),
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
            "intervals": self.intervals,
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
        iv = self.intervals
        if iv is not None:
            m = iv["metrics"]
            lines.append(
                f"\n{100 * iv['confidence']:.0f}% intervals (bootstrap over {iv['n_clusters']} "
                f"routes, {iv['replicates']} replicates): "
                f"SR@{self.config.threshold_m:.0f} {format_interval(float(s['sr']), m['sr'])}, "
                f"SPL {format_interval(float(s['spl']), m['spl'])}, "
                f"NE {format_interval(float(s['ne_m']), m['ne_m'])}"
            )
        return "\n".join(lines) + "\n"

    def files(self) -> dict[str, str]:
        """The report's files: ``navigation.json``, ``navigation.md``, ``steps.csv``."""
        return {
            "navigation.json": json_text(self.to_dict()),
            "navigation.md": self.to_markdown(),
            "steps.csv": csv_text(self.steps_frame()),
        }


def navigate(
    ds: EvalDataset,
    localizer: Localizer,
    routes: Sequence[Route],
    config: NavigationConfig | None = None,
    *,
    renderer: ViewRenderer | None = None,
    progress: Progress = NULL_PROGRESS,
) -> NavigationReport:
    """Fly every route with one localizer."""
    cfg = config or NavigationConfig()
    t0 = time.perf_counter()
    results = []
    progress.start("navigate", len(routes))
    for route in routes:
        results.append(fly_route(route, localizer, ds, cfg, renderer))
        progress.advance()
    return NavigationReport(
        localizer=localizer.name,
        dataset=str(ds.root),
        config=cfg,
        results=results,
        seconds=time.perf_counter() - t0,
    )
