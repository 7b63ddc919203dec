"""Evaluation of localizers on built datasets, baselines, and the Bearing-Naver benchmark.

A consumer of datasets: it never writes into one. Any localizer that writes a predictions file
(``schemas/predictions.schema.json``) is scored with the paper's metrics (CONVENTIONS section
7); localizers that implement :class:`Localizer` can also be run directly, on a split or in
the navigation loop (CONVENTIONS section 8). Plots need matplotlib (Agg backend) and are only
made when asked for. No torch.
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
from .dataset import SPLITS, CityInfo, EvalDataset, select_split
from .localizer import (
    LOCALIZERS,
    BaseLocalizer,
    BlockContext,
    Localizer,
    LocalizerFactory,
    Pose,
    Prediction,
    available_localizers,
    make_localizer,
    parse_params,
    register_localizer,
)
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
    STEP_COLUMNS,
    NavigationConfig,
    NavigationReport,
    RouteResult,
    SatelliteViewRenderer,
    ViewRenderer,
    fly_route,
    navigate,
    navigation_summary,
)
from .predictions import PREDICTION_COLUMNS, predictions_frame, read_predictions, write_predictions
from .routes import (
    Route,
    generate_routes,
    is_navigable,
    read_routes,
    route_length_m,
    routes_to_geojson,
    write_routes,
)

__all__ = [
    "BASELINES",
    "HSR_RADII_DEG",
    "LOCALIZERS",
    "LSR_RADII_M",
    "PREDICTION_COLUMNS",
    "SPLITS",
    "STEP_COLUMNS",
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
    "Route",
    "RouteResult",
    "RunStats",
    "SatelliteViewRenderer",
    "ViewRenderer",
    "available_localizers",
    "compute_metrics",
    "evaluate",
    "fly_route",
    "generate_routes",
    "heading_errors_deg",
    "is_navigable",
    "localization_errors_m",
    "make_localizer",
    "metrics_markdown",
    "navigate",
    "navigation_summary",
    "parse_params",
    "predict_rows",
    "predictions_frame",
    "quadrant",
    "read_predictions",
    "read_routes",
    "recall_hits",
    "register_localizer",
    "route_length_m",
    "routes_to_geojson",
    "run_baseline",
    "run_benchmark",
    "sample_errors",
    "select_split",
    "subsample",
    "write_predictions",
    "write_routes",
]
