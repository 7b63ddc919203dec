"""Evaluation of localizers on built datasets, baselines, and the Bearing-Naver benchmark.

A consumer of datasets: it never writes into one. Any localizer that writes a predictions file
(``schemas/predictions.schema.json``) is scored with the paper's metrics (CONVENTIONS section
7); localizers that implement :class:`Localizer` can also be run directly, on a split or in
the navigation loop (CONVENTIONS section 8). :mod:`.reports` writes every file;
:mod:`.commands` holds each evaluator command as one call. Plots need matplotlib (Agg
backend) and are only made when asked for. No torch.
"""

from __future__ import annotations

from .baselines import (
    BASELINES,
    FeatureMatching,
    M2TOracle,
    M2TRetrieval,
    OracleNoise,
    RunStats,
    predict_rows,
    run_baseline,
    subsample,
)
from .benchmark import BenchmarkReport, BenchmarkRow, run_benchmark
from .dataset import VIEWS, CityInfo, EvalDataset, query_column, select_view
from .localizer import BaseLocalizer, BlockContext, Localizer, Pose, Prediction
from .metrics import (
    HSR_RADII_DEG,
    LSR_RADII_M,
    EvaluationReport,
    MetricSet,
    compute_metrics,
    evaluate,
    heading_errors_deg,
    localization_errors_m,
    metrics_markdown,
    quadrant,
    recall_hits,
    sample_errors,
)
from .navigation import (
    HEADING_MODES,
    STEP_COLUMNS,
    NavigationConfig,
    NavigationReport,
    RouteResult,
    fly_route,
    heading_mode,
    navigate,
    navigation_summary,
)
from .predictions import PREDICTION_COLUMNS, predictions_frame, read_predictions
from .registry import (
    LOCALIZERS,
    LocalizerFactory,
    available_localizers,
    make_localizer,
    parse_params,
    register_localizer,
)
from .reports import (
    write_evaluation,
    write_files,
    write_navigation,
    write_predictions,
    write_routes,
)
from .routes import (
    ROUTE_COORDS,
    Route,
    generate_routes,
    is_navigable,
    read_routes,
    route_length_m,
    routes_to_geojson,
)
from .views import (
    QueryViewRenderer,
    SatelliteViewRenderer,
    UavViewRenderer,
    ViewRenderer,
    make_renderer,
)

__all__ = [
    "BASELINES",
    "HEADING_MODES",
    "HSR_RADII_DEG",
    "LOCALIZERS",
    "LSR_RADII_M",
    "PREDICTION_COLUMNS",
    "ROUTE_COORDS",
    "STEP_COLUMNS",
    "VIEWS",
    "BaseLocalizer",
    "BenchmarkReport",
    "BenchmarkRow",
    "BlockContext",
    "CityInfo",
    "EvalDataset",
    "EvaluationReport",
    "FeatureMatching",
    "Localizer",
    "LocalizerFactory",
    "M2TOracle",
    "M2TRetrieval",
    "MetricSet",
    "NavigationConfig",
    "NavigationReport",
    "OracleNoise",
    "Pose",
    "Prediction",
    "QueryViewRenderer",
    "Route",
    "RouteResult",
    "RunStats",
    "SatelliteViewRenderer",
    "UavViewRenderer",
    "ViewRenderer",
    "available_localizers",
    "compute_metrics",
    "evaluate",
    "fly_route",
    "generate_routes",
    "heading_errors_deg",
    "heading_mode",
    "is_navigable",
    "localization_errors_m",
    "make_localizer",
    "make_renderer",
    "metrics_markdown",
    "navigate",
    "navigation_summary",
    "parse_params",
    "predict_rows",
    "predictions_frame",
    "quadrant",
    "query_column",
    "read_predictions",
    "read_routes",
    "recall_hits",
    "register_localizer",
    "route_length_m",
    "routes_to_geojson",
    "run_baseline",
    "run_benchmark",
    "sample_errors",
    "select_view",
    "subsample",
    "write_evaluation",
    "write_files",
    "write_navigation",
    "write_predictions",
    "write_routes",
]
