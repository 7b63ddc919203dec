"""Writing the evaluator's files: the one place reports, predictions, routes and figures land.

Reports (:class:`~.metrics.EvaluationReport`, :class:`~.navigation.NavigationReport`,
:class:`~.benchmark.BenchmarkReport`) give their files as text (``files()``); they are staged
and land all at once (:func:`bearing_data.io.staging.staged`), figures likewise into their own
folder. Single files (predictions, routes) are written with
:func:`bearing_data.io.codecs.write_atomic`.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from pathlib import Path

import pandas as pd

from bearing_data.io.codecs import write_atomic
from bearing_data.io.staging import staged

from .dataset import EvalDataset
from .encoding import csv_text, json_text
from .metrics import EvaluationReport
from .navigation import NavigationReport
from .predictions import check_predictions, predictions_suffix, require_parquet
from .routes import Route, routes_to_geojson

__all__ = [
    "write_evaluation",
    "write_figures",
    "write_files",
    "write_navigation",
    "write_predictions",
    "write_routes",
]


def write_files(out: Path, files: Mapping[str, str]) -> None:
    """Text files (relative name -> text) into the folder ``out``, all at once."""
    with staged(out) as stage:
        for rel, text in files.items():
            stage.write_text(rel, text)


def write_figures(out: Path, draw: Callable[[Path], list[Path]]) -> list[Path]:
    """PNG figures that ``draw`` writes into a folder, landing in ``out`` all at once; their
    names (under ``out``)."""
    with staged(out) as stage:
        drawn = draw(stage.path)
    return [out / p.relative_to(stage.path) for p in drawn]


def write_evaluation(
    report: EvaluationReport, ds: EvalDataset, out: Path, plots: Path | None = None
) -> list[Path]:
    """``evaluation.json``, ``evaluation.md`` and ``errors.csv`` into ``out``; with ``plots``,
    every localization figure there. Returns the figures."""
    write_files(out, report.files())
    if plots is None:
        return []
    from .plots import write_evaluation_plots

    return write_figures(plots, lambda folder: write_evaluation_plots(report, ds, folder))


def write_navigation(
    report: NavigationReport, ds: EvalDataset, out: Path, plots: Path | None = None
) -> list[Path]:
    """``navigation.json``, ``navigation.md`` and ``steps.csv`` into ``out``; with ``plots``,
    one trajectory figure per route there. Returns the figures."""
    write_files(out, report.files())
    if plots is None:
        return []
    from .plots import write_navigation_plots

    return write_figures(plots, lambda folder: write_navigation_plots(report, ds, folder))


def write_predictions(df: pd.DataFrame, path: Path) -> Path:
    """Write a predictions table (CSV or Parquet by suffix, checked against the schema)."""
    suffix = predictions_suffix(path)
    check_predictions(df, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".csv":
        data = csv_text(df).encode("utf-8")
    else:
        require_parquet()
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        data = buf.getvalue()
    write_atomic(path, data)
    return path


def write_routes(routes: list[Route], path: Path) -> Path:
    """Write routes as GeoJSON (bearing-data's route format)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json_text(routes_to_geojson(routes)).encode("utf-8"))
    return path
