"""``bearing-data benchmark``: every baseline on one split and on the same routes, one table.

Each method predicts the same samples (the whole split, or the same even subsample with
``limit``), is scored by :func:`~bearing_data.evaluation.metrics.evaluate`, then flies the
same routes (``n_routes`` generated per city with a fixed seed, or a routes file). With
``view="uav"`` the queries are the samples' rendered UAV views (samples without one are
skipped, with a note) and the routes are flown on UAV views rendered at the real pose
(:class:`~bearing_data.evaluation.views.UavViewRenderer`). Generated routes lie on the
split's ground (20 in all by default), so navigation is scored on held-out ground too. The
table has the paper's columns: R@1, LSR@15, HSR@15, MLE, MHE, SR@20, SPL, NE, each with its
95 % interval.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data.errors import DatasetError, ParameterError

from .baselines import BASELINES, RunStats, predict_rows, subsample
from .bootstrap import format_interval
from .dataset import EvalDataset
from .encoding import csv_text, json_text, report_header, safe_name
from .ground import split_ground
from .metrics import DASH, EvaluationReport, evaluate, metric_value
from .navigation import NavigationConfig, NavigationReport, navigate
from .registry import make_localizer
from .reports import write_files
from .routes import Route, generate_routes, routes_to_geojson
from .views import ViewRenderer, make_renderer

__all__ = ["DEFAULT_ROUTES", "BenchmarkReport", "BenchmarkRow", "run_benchmark", "split_routes"]

#: Routes a benchmark generates by default, in all (shared over the split's cities).
DEFAULT_ROUTES = 20


@dataclass
class BenchmarkRow:
    """One method's predictions and its localization and navigation results."""

    method: str
    evaluation: EvaluationReport
    run: RunStats
    navigation: NavigationReport | None
    predictions: pd.DataFrame

    def to_dict(self) -> dict[str, Any]:
        nav = self.navigation.summary if self.navigation else None
        return {
            "method": self.method,
            "localization": self.evaluation.overall.to_dict(),
            "failures": self.run.failures,
            "queries_per_second": self.run.queries_per_second,
            "predict_seconds": self.run.predict_seconds,
            "navigation": nav,
            "navigation_seconds": self.navigation.seconds if self.navigation else None,
            "localization_intervals": self.evaluation.intervals,
            "navigation_intervals": self.navigation.intervals if self.navigation else None,
        }


@dataclass
class BenchmarkReport:
    """All methods of one benchmark run."""

    dataset: str
    split: str
    n_samples: int
    routes: list[Route]
    rows: list[BenchmarkRow] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/evaluation.schema.json``, kind ``benchmark``)."""
        return {
            **report_header("benchmark", self.dataset),
            "split": self.split,
            "n_samples": self.n_samples,
            "routes": [r.route_id for r in self.routes],
            "methods": [r.to_dict() for r in self.rows],
            "seconds": self.seconds,
            "notes": self.notes,
        }

    def to_markdown(self) -> str:
        """The paper-style table (rows: methods), each number with its 95 % interval
        (``14.30 [13.10, 15.60]``: clusters of samples, routes for navigation)."""
        lines = [
            "| Method | R@1 | LSR@15 | HSR@15 | MLE (m) | MHE (°) | SR@20 | SPL | NE (m) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            ev = r.evaluation
            cells = [
                format_interval(metric_value(ev.overall, key), ev.interval(key))
                for key in ("recall_at_1", "lsr_15", "hsr_15", "mle_m", "mhe_deg")
            ]
            nav = r.navigation
            for key in ("sr", "spl", "ne_m"):
                if nav is None:
                    cells.append(DASH)
                    continue
                iv = nav.intervals
                cells.append(
                    format_interval(float(nav.summary[key]), iv["metrics"][key] if iv else None)
                )
            lines.append("| " + " | ".join([r.method, *cells]) + " |")
        notes = self.interval_notes()
        return "\n".join(lines) + "\n" + (f"\n{notes}\n" if notes else "")

    def interval_notes(self) -> str:
        """How the table's intervals were drawn (from the first method's reports)."""
        if not self.rows:
            return ""
        ev, nav = self.rows[0].evaluation.intervals, self.rows[0].navigation
        parts = []
        if ev is not None:
            parts.append(f"localization over {ev['n_clusters']} {ev['cluster']}s")
        niv = nav.intervals if nav is not None else None
        if niv is not None:
            parts.append(f"navigation over {niv['n_clusters']} routes")
        if not parts:
            return ""
        conf = (ev or niv or {}).get("confidence", 0.95)
        reps = (ev or niv or {}).get("replicates")
        return (
            f"[lo, hi]: {100 * conf:.0f}% expanded-percentile cluster-bootstrap intervals, "
            f"{reps} replicates, resampling {' and '.join(parts)}."
        )

    def files(self) -> dict[str, str]:
        """Every file of the run: per method its predictions, evaluation and (with routes)
        navigation report and steps; the routes; the benchmark table as JSON and Markdown."""
        files: dict[str, str] = {}
        for row in self.rows:
            safe = safe_name(row.method)
            files[f"predictions_{safe}.csv"] = csv_text(row.predictions)
            files[f"evaluation_{safe}.json"] = json_text(row.evaluation.to_dict())
            if row.navigation is not None:
                files[f"navigation_{safe}.json"] = json_text(row.navigation.to_dict())
                files[f"steps_{safe}.csv"] = csv_text(row.navigation.steps_frame())
        files["routes.geojson"] = json_text(routes_to_geojson(self.routes))
        files["benchmark.json"] = json_text(self.to_dict())
        files["benchmark.md"] = self.to_markdown()
        return files


def split_routes(
    ds: EvalDataset, split: str, n_routes: int | None, seed: int, notes: list[str]
) -> list[Route]:
    """Generated routes on the split's ground, per city of the split (see
    :func:`run_benchmark`); a city that fits none is noted."""
    cities = sorted(ds.split(split)["city_id"].astype(str).unique())
    per_city = n_routes or max(1, math.ceil(DEFAULT_ROUTES / max(len(cities), 1)))
    routes: list[Route] = []
    for cid in cities:
        ground = None if split == "all" else split_ground(ds, split, cid)
        try:
            routes.extend(generate_routes(ds, cid, per_city, seed=seed, ground=ground))
        except DatasetError as exc:
            notes.append(f"no routes on city {cid}: {exc.args[0] if exc.args else exc}")
    if split != "all":
        notes.append(
            f"{len(routes)} routes generated on the ground of split '{split}' (every leg, "
            "with a 20 m margin, on the split's blocks)"
        )
    return routes


def run_benchmark(
    dataset: EvalDataset | Path,
    split: str = "test",
    *,
    methods: Sequence[str] = BASELINES,
    params: dict[str, dict[str, Any]] | None = None,
    routes: list[Route] | None = None,
    n_routes: int | None = None,
    route_seed: int = 0,
    limit: int | None = None,
    nav_config: NavigationConfig | None = None,
    out_dir: Path | None = None,
    log: Callable[[str], None] | None = None,
    view: str = "sat",
    renderer: ViewRenderer | None = None,
) -> BenchmarkReport:
    """Run every method on a split and on the routes; write everything under ``out_dir``.

    ``view`` picks the query images (``sat`` or ``uav``) and, unless ``renderer`` is given,
    the navigation renderer (:func:`~bearing_data.evaluation.views.make_renderer`). Without
    ``routes``, ``n_routes`` routes per city of the split are generated on the split's ground
    (:func:`~.ground.split_ground`: for a city hold-out the test city, for a region split its
    test cells); by default :data:`DEFAULT_ROUTES` in all, shared over the split's cities. A
    city whose ground fits no route gets none (noted); with no route at all there is no
    navigation.
    """
    if routes is None and n_routes is not None and n_routes < 1:
        raise ParameterError(f"--n-routes is {n_routes}", "ask for at least one route")
    t0 = time.perf_counter()
    ds = dataset if isinstance(dataset, EvalDataset) else EvalDataset(Path(dataset))
    queries, skipped = ds.queries(split, view)
    renderer = renderer or make_renderer(ds, view)
    rows = subsample(queries, limit)
    notes: list[str] = []
    if routes is None:
        routes = split_routes(ds, split, n_routes, route_seed, notes)
    report = BenchmarkReport(str(ds.root), split, len(rows), routes, notes=notes)
    if view != "sat":
        report.notes.append(
            f"view {view}: queries are the "
            f"{'rendered UAV views' if view == 'uav' else 'query-epoch patches'}; {skipped} of "
            f"{len(queries) + skipped} split samples have none and are skipped"
        )
    if limit is not None and limit < len(queries):
        report.notes.append(f"every method scored on the same {len(rows)} evenly spaced samples")
    for name in methods:
        localizer = make_localizer(name, for_dataset=ds.root, **(params or {}).get(name, {}))
        preds, stats = predict_rows(localizer, ds, rows, view=view)
        ev = evaluate(ds, preds, split, method=name, partial=limit is not None, view=view)
        nav = None
        if routes:
            again = make_localizer(name, for_dataset=ds.root, **(params or {}).get(name, {}))
            nav = navigate(ds, again, routes, nav_config, renderer=renderer)
            nav.notes.append(f"view: {view}")
        report.rows.append(BenchmarkRow(name, ev, stats, nav, preds))
        if len(report.rows) == 1:
            report.notes.extend(n for n in ev.notes if "intervals are rough" in n)
        if log:
            log(f"{name}: {stats.n} samples at {stats.queries_per_second:.1f} queries/s")
    report.seconds = time.perf_counter() - t0
    if out_dir is not None:
        write_files(out_dir, report.files())
    return report
