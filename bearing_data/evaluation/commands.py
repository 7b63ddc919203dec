"""The evaluator's commands as library calls: each checks its values, runs, writes its files.

``bearing-data evaluate``, ``baseline``, ``routes``, ``navigate`` and ``benchmark`` parse their
options and call one function here, so a Python caller gets the same checks, errors and files
(written by :mod:`.reports`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data.errors import ParameterError
from bearing_data.io.staging import check_output_path
from bearing_data.progress import NULL_PROGRESS, Progress

from .baselines import BASELINES, RunStats, predict_rows, subsample
from .benchmark import BenchmarkReport, run_benchmark
from .compare import ComparisonReport, compare_predictions
from .dataset import EvalDataset
from .ground import split_ground
from .localizer import Localizer
from .metrics import EvaluationReport, evaluate
from .navigation import NavigationConfig, NavigationReport, heading_mode, navigate
from .predictions import read_predictions
from .registry import make_localizer, parse_params
from .reports import (
    write_evaluation,
    write_files,
    write_navigation,
    write_predictions,
    write_routes,
)
from .routes import Route, generate_routes, read_routes
from .views import make_renderer

__all__ = [
    "BaselineRun",
    "baseline_command",
    "benchmark_command",
    "compare_command",
    "evaluate_command",
    "navigate_command",
    "routes_command",
]

#: Localizer parameters: a mapping, or ``KEY=VALUE`` texts (see :func:`.parse_params`).
Params = Mapping[str, Any] | Sequence[str]


def _localizer(name: str, params: Params, ds: EvalDataset) -> Localizer:
    values = params if isinstance(params, Mapping) else parse_params(params)
    return make_localizer(name, for_dataset=ds.root, **values)


def evaluate_command(
    dataset: Path,
    predictions: Path,
    out: Path,
    *,
    split: str = "test",
    plots: Path | None = None,
    method: str | None = None,
    partial: bool = False,
    view: str = "sat",
) -> tuple[EvaluationReport, list[Path]]:
    """Score a predictions file on a split; write the report into ``out`` (and figures into
    ``plots``). Returns the report and the figures."""
    if plots is not None:
        check_output_path(plots, "--plots", folder=True)
    ds = EvalDataset(dataset)
    preds = read_predictions(predictions)
    report = evaluate(
        ds, preds, split, method=method, source=str(predictions), partial=partial, view=view
    )
    return report, write_evaluation(report, ds, out, plots)


def compare_command(
    dataset: Path,
    predictions: tuple[Path, Path],
    out: Path,
    *,
    split: str = "test",
    partial: bool = False,
    view: str = "sat",
) -> ComparisonReport:
    """The paired difference of two predictions files on a split (A - B, with its interval);
    ``comparison.json`` and ``comparison.md`` into ``out``."""
    check_output_path(out, "--out", folder=True)
    a, b = predictions
    if a.resolve() == b.resolve():
        raise ParameterError(f"--compare names '{a}' twice", "give two different predictions files")
    ds = EvalDataset(dataset)
    report = compare_predictions(
        ds, read_predictions(a), read_predictions(b), split, methods=(a.stem, b.stem),
        sources=(str(a), str(b)), partial=partial, view=view,
    )  # fmt: skip
    write_files(out, report.files())
    return report


@dataclass(frozen=True)
class BaselineRun:
    """A localizer's predictions on a split and how it ran; ``skipped`` samples had no view."""

    predictions: pd.DataFrame
    stats: RunStats
    n_queries: int
    skipped: int


def baseline_command(
    name: str,
    dataset: Path,
    out: Path,
    *,
    split: str = "test",
    limit: int | None = None,
    params: Params = (),
    view: str = "sat",
    progress: Progress = NULL_PROGRESS,
    note: Callable[[str], None] | None = None,
) -> BaselineRun:
    """Run a registered localizer on a split (at most ``limit`` evenly spaced samples) and
    write its predictions file; ``note`` hears, before the run, how many samples lack the
    view."""
    check_output_path(out, "--out")
    ds = EvalDataset(dataset)
    localizer = _localizer(name, params, ds)
    queries, skipped = ds.queries(split, view)
    if skipped and note is not None:
        note(
            f"view {view}: {skipped} of {len(queries) + skipped} samples of split '{split}' "
            f"have no {'UAV view' if view == 'uav' else 'query-epoch patch'}; skipped"
        )
    rows = subsample(queries, limit)
    preds, stats = predict_rows(localizer, ds, rows, progress, view=view)
    write_predictions(preds, out)
    return BaselineRun(preds, stats, len(queries), skipped)


def routes_command(
    dataset: Path,
    out: Path,
    *,
    city: str | None = None,
    n: int = 2,
    seed: int = 0,
    split: str | None = None,
    **limits: Any,
) -> list[Route]:
    """Seeded routes on one city (or every city; with ``split``, every city of the split),
    written as GeoJSON to ``out``; with ``split`` every leg lies on the split's ground
    (:func:`~.ground.split_ground`); ``limits`` are :func:`~.routes.generate_routes`'s
    (``min_length``, ``max_waypoints``, ...)."""
    check_output_path(out, "--out")
    ds = EvalDataset(dataset)
    routes: list[Route] = []
    if city:
        cities = [city]
    elif split:
        cities = sorted(ds.split(split)["city_id"].astype(str).unique())
    else:
        cities = ds.city_ids
    for cid in cities:
        ground = split_ground(ds, split, cid) if split else None
        routes.extend(generate_routes(ds, cid, n, seed=seed, ground=ground, **limits))
    write_routes(routes, out)
    return routes


def navigate_command(
    dataset: Path,
    localizer: str,
    routes: Path,
    out: Path,
    *,
    city: str | None = None,
    plots: Path | None = None,
    params: Params = (),
    heading: str = "reference",
    step: float = 25.0,
    threshold: float = 20.0,
    step_limit: float = 3.0,
    drift: float = 0.0,
    coords: str = "auto",
    view: str = "sat",
    uav_tilt: float | None = None,
) -> tuple[NavigationReport, list[Path]]:
    """Fly the routes of a file with a localizer; write the report into ``out`` (and one
    trajectory figure per route into ``plots``). Returns the report and the figures."""
    if plots is not None:
        check_output_path(plots, "--plots", folder=True)
    ds = EvalDataset(dataset)
    route_list = read_routes(routes, ds, city, coords=coords)
    config = NavigationConfig(
        step_m=step,
        threshold_m=threshold,
        step_limit_factor=step_limit,
        heading_mode=heading_mode(heading),
        heading_drift_deg=drift,
    )
    loc = _localizer(localizer, params, ds)
    renderer = make_renderer(ds, view, tilt_deg=uav_tilt)
    report = navigate(ds, loc, route_list, config, renderer=renderer)
    report.notes.append(f"view: {view}")
    for r in route_list:
        report.notes.extend(f"{r.route_id}: {n}" for n in r.notes)
    return report, write_navigation(report, ds, out, plots)


def benchmark_command(
    dataset: Path,
    *,
    split: str = "test",
    out: Path | None = None,
    methods: Sequence[str] = (),
    routes: Path | None = None,
    n_routes: int | None = None,
    route_seed: int = 0,
    limit: int | None = None,
    heading: str = "reference",
    view: str = "sat",
    uav_tilt: float | None = None,
    log: Callable[[str], None] | None = None,
) -> BenchmarkReport:
    """Every method (default: the baselines) on a split and on the same routes (a file, or
    ``n_routes`` generated per city on the split's ground, 20 in all by default); every
    output into ``out``."""
    if out is not None:
        check_output_path(out, "--out", folder=True)
    ds = EvalDataset(dataset)
    route_list = read_routes(routes, ds) if routes is not None else None
    return run_benchmark(
        ds, split, methods=methods or BASELINES, routes=route_list, n_routes=n_routes,
        route_seed=route_seed, limit=limit,
        nav_config=NavigationConfig(heading_mode=heading_mode(heading)), out_dir=out, log=log,
        view=view, renderer=make_renderer(ds, view, tilt_deg=uav_tilt),
    )  # fmt: skip
