"""Localization and heading metrics of the paper (CONVENTIONS section 7), exactly as defined.

* **Recall@1**: the predicted offset lies in the same quadrant of the block as the truth, i.e.
  the nearest of the four tiles is the true one. Quadrants are half-open like tiles: an offset
  ``x >= 0`` is on the right (tiles p2, p4), ``x < 0`` on the left; ``y >= 0`` is the bottom
  row (p3, p4). So an offset of exactly 0 belongs to the right/bottom tile, as the pixel
  ``u = cx`` belongs to the tile that starts at ``cx``. (A literal ``sign(x_pred) == sign(x)``
  would make 0 match only 0.)
* **LSR@r** / **HSR@r**: percentage of samples with localization error <= r metres / heading
  error <= r degrees, r in 5, 10, ..., 30.
* **MLE / MedLE**: mean / median localization error in metres: the geodesic distance (pyproj
  ``Geod`` on WGS84, through the city's own georeference) between the true centre (u, v) and
  the predicted pixel ``(cx + x_pred * unit, cy + y_pred * unit)``.
* **MHE / MedHE**: mean / median heading error in degrees: the angle in [0, 180] between the
  predicted and true heading vectors (so 359 deg vs 1 deg is 2 deg).

Predictions without any heading get no heading metrics (None, shown as "—"). When only some
rows lack a heading (e.g. a matcher's failures), each such row counts as a 180 deg error: a
missing answer is scored as the worst answer, and the count is reported.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from bearing_data.errors import DatasetError

from .bootstrap import (
    CONFIDENCE,
    FEW_CLUSTERS,
    REPLICATES,
    format_interval,
    intervals,
    resampling,
    sample_clusters,
)
from .dataset import EvalDataset
from .encoding import csv_text, json_text, report_header

__all__ = [
    "HSR_RADII_DEG",
    "INTERVAL_METRICS",
    "LSR_RADII_M",
    "EvaluationReport",
    "MetricSet",
    "compute_metrics",
    "evaluate",
    "heading_errors_deg",
    "interval_columns",
    "localization_errors_m",
    "localization_intervals",
    "metric_value",
    "metrics_markdown",
    "quadrant",
    "recall_hits",
    "sample_errors",
]

FloatArray = NDArray[np.float64]
LSR_RADII_M: tuple[int, ...] = (5, 10, 15, 20, 25, 30)
HSR_RADII_DEG: tuple[int, ...] = (5, 10, 15, 20, 25, 30)
MISSING_HEADING_ERROR_DEG = 180.0
DASH = "—"
#: The metrics given a confidence interval (keys of ``intervals.metrics``), with their labels.
INTERVAL_METRICS: dict[str, str] = {
    "recall_at_1": "R@1", "lsr_15": "LSR@15", "hsr_15": "HSR@15", "mle_m": "MLE (m)",
    "medle_m": "MedLE (m)", "mhe_deg": "MHE (°)", "medhe_deg": "MedHE (°)",
}  # fmt: skip
#: Columns of ``errors.csv`` copied from the truth and the prediction, after ``v_pred``.
_PREDICTED_COLUMNS = ("x_norm", "y_norm", "x_pred", "y_pred", "cos_pred", "sin_pred")


# ----------------------------------------------------------------------------- per sample
def quadrant(x: ArrayLike, y: ArrayLike) -> NDArray[np.int64]:
    """Slot index 0..3 (p1..p4) of image-frame offsets; 0 goes right/bottom (half-open)."""
    xa, ya = np.asarray(x, float), np.asarray(y, float)
    return np.asarray((xa >= 0).astype(np.int64) + 2 * (ya >= 0).astype(np.int64))


def recall_hits(x: ArrayLike, y: ArrayLike, x_pred: ArrayLike, y_pred: ArrayLike) -> NDArray[Any]:
    """Whether each prediction lies in the true quadrant (the Recall@1 hit)."""
    return np.asarray(quadrant(x, y) == quadrant(x_pred, y_pred))


def heading_errors_deg(
    cos_true: ArrayLike, sin_true: ArrayLike, cos_pred: ArrayLike, sin_pred: ArrayLike
) -> FloatArray:
    """Angle in degrees, [0, 180], between true and predicted heading vectors; NaN where the
    prediction has no heading (non-finite or zero vector). Vectors need not be unit length."""
    ct, st = np.asarray(cos_true, float), np.asarray(sin_true, float)
    cp, sp = np.asarray(cos_pred, float), np.asarray(sin_pred, float)
    cross = ct * sp - st * cp
    dot = ct * cp + st * sp
    with np.errstate(invalid="ignore"):
        err = np.degrees(np.abs(np.arctan2(cross, dot)))
        usable = np.isfinite(cp) & np.isfinite(sp) & (np.hypot(cp, sp) > 1e-12)
    return np.asarray(np.where(usable, err, np.nan), dtype=np.float64)


def localization_errors_m(
    ds: EvalDataset, rows: pd.DataFrame, x_pred: ArrayLike, y_pred: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Geodesic errors (m) and predicted pixels (u_pred, v_pred) of rows of ``metadata.csv``."""
    xp, yp = np.asarray(x_pred, float), np.asarray(y_pred, float)
    err = np.empty(len(rows))
    up = np.empty(len(rows))
    vp = np.empty(len(rows))
    cities = rows["city_id"].astype(str).to_numpy()
    for cid in np.unique(cities):
        m = cities == cid
        info = ds.city(str(cid))
        sub = rows[m]
        cx, cy = info.block_centers(
            sub["block_x"].to_numpy(np.int64), sub["block_y"].to_numpy(np.int64)
        )
        unit = info.norm_unit
        up[m] = cx + xp[m] * unit
        vp[m] = cy + yp[m] * unit
        truth = np.column_stack([sub["u"].to_numpy(float), sub["v"].to_numpy(float)])
        err[m] = info.georef.distances(truth, np.column_stack([up[m], vp[m]]))
    return err, up, vp


def sample_errors(ds: EvalDataset, rows: pd.DataFrame, preds: pd.DataFrame) -> pd.DataFrame:
    """Per-sample errors of predictions for metadata rows (matched by ``sample_id``)."""
    merged = rows.merge(preds, on="sample_id", how="inner", validate="one_to_one")
    loc, up, vp = localization_errors_m(ds, merged, merged["x_pred"], merged["y_pred"])
    head = heading_errors_deg(
        merged["x_cosa"], merged["y_sina"], merged["cos_pred"], merged["sin_pred"]
    )
    columns: dict[str, Any] = {c: merged[c].astype(str) for c in ("sample_id", "city_id")}
    columns |= {c: merged[c].astype(int) for c in ("block_x", "block_y")}
    columns |= {c: merged[c].astype(float) for c in ("u", "v", "heading_deg")}
    columns |= {"u_pred": up, "v_pred": vp}
    columns |= {c: merged[c].astype(float) for c in _PREDICTED_COLUMNS}
    columns |= {
        "loc_error_m": loc,
        "heading_error_deg": head,
        "recall_hit": recall_hits(
            merged["x_norm"], merged["y_norm"], merged["x_pred"], merged["y_pred"]
        ),
    }
    out = pd.DataFrame(columns)
    for k in range(1, 5):
        col = f"iou_p{k}"
        if col in merged.columns:
            out[col] = merged[col].astype(float)
    if "failed" in merged.columns:
        out["failed"] = merged["failed"].fillna(False).astype(bool)
    return out


# ----------------------------------------------------------------------------- aggregates
@dataclass(frozen=True)
class MetricSet:
    """The paper's metrics over a set of samples; heading entries are None without heading."""

    n: int
    recall_at_1: float
    lsr: dict[int, float]
    hsr: dict[int, float] | None
    mle: float
    medle: float
    mhe: float | None
    medhe: float | None
    heading_missing: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``evaluation.schema.json#/$defs/metrics``)."""
        return {
            "n": self.n,
            "recall_at_1": self.recall_at_1,
            "lsr": {str(r): v for r, v in self.lsr.items()},
            "hsr": None if self.hsr is None else {str(r): v for r, v in self.hsr.items()},
            "mle_m": self.mle,
            "medle_m": self.medle,
            "mhe_deg": self.mhe,
            "medhe_deg": self.medhe,
            "heading_missing": self.heading_missing,
        }


def _rate(errors: FloatArray, radius: float) -> float:
    return float(np.count_nonzero(errors <= radius) * 100.0 / errors.size)


def compute_metrics(
    loc_error_m: ArrayLike, heading_error_deg: ArrayLike, hits: ArrayLike
) -> MetricSet:
    """Recall@1, LSR/HSR at every radius, MLE/MedLE, MHE/MedHE of per-sample errors."""
    loc = np.asarray(loc_error_m, float)
    head = np.asarray(heading_error_deg, float)
    hit = np.asarray(hits, bool)
    if loc.size == 0:
        raise DatasetError("no samples to evaluate")
    missing = int(np.count_nonzero(~np.isfinite(head)))
    hsr: dict[int, float] | None
    if missing == head.size:
        hsr, mhe, medhe = None, None, None
        missing = 0
    else:
        h = np.where(np.isfinite(head), head, MISSING_HEADING_ERROR_DEG)
        hsr = {r: _rate(h, r) for r in HSR_RADII_DEG}
        mhe, medhe = float(h.mean()), float(np.median(h))
    return MetricSet(
        n=int(loc.size),
        recall_at_1=float(np.count_nonzero(hit) * 100.0 / hit.size),
        lsr={r: _rate(loc, r) for r in LSR_RADII_M},
        hsr=hsr,
        mle=float(loc.mean()),
        medle=float(np.median(loc)),
        mhe=mhe,
        medhe=medhe,
        heading_missing=missing,
    )


def _metrics_of(errors: pd.DataFrame) -> MetricSet:
    return compute_metrics(
        errors["loc_error_m"].to_numpy(), errors["heading_error_deg"].to_numpy(),
        errors["recall_hit"].to_numpy(),
    )  # fmt: skip


def interval_columns(errors: pd.DataFrame) -> dict[str, tuple[ArrayLike | None, str]]:
    """Per-sample values behind each metric of :data:`INTERVAL_METRICS` and whether it is
    their mean or median (rates as 0/100 values; heading None without any heading)."""
    loc = errors["loc_error_m"].to_numpy(np.float64)
    head = errors["heading_error_deg"].to_numpy(np.float64)
    h = None
    if np.isfinite(head).any():
        h = np.where(np.isfinite(head), head, MISSING_HEADING_ERROR_DEG)
    hit = errors["recall_hit"].to_numpy(bool)
    return {
        "recall_at_1": (100.0 * hit, "mean"),
        "lsr_15": (100.0 * (loc <= 15), "mean"),
        "hsr_15": (None if h is None else 100.0 * (h <= 15), "mean"),
        "mle_m": (loc, "mean"),
        "medle_m": (loc, "median"),
        "mhe_deg": (h, "mean"),
        "medhe_deg": (h, "median"),
    }


def localization_intervals(
    errors: pd.DataFrame,
    cell: int | None = None,
    *,
    seed: int = 0,
    replicates: int = REPLICATES,
    confidence: float = CONFIDENCE,
) -> dict[str, Any]:
    """95 % cluster-bootstrap intervals of :data:`INTERVAL_METRICS` over per-sample errors,
    resampling blocks (region cells of ``cell`` blocks for a region split)."""
    keys, unit = sample_clusters(errors, cell)
    res = resampling(keys, unit=unit, seed=seed, replicates=replicates)
    metrics = intervals(interval_columns(errors), res, confidence)
    return {**res.describe(confidence), "metrics": metrics}


def metric_value(m: MetricSet, key: str) -> float | None:
    """The value of one :data:`INTERVAL_METRICS` key in a metric set."""
    if key == "lsr_15":
        return m.lsr[15]
    if key == "hsr_15":
        return None if m.hsr is None else m.hsr[15]
    return {"recall_at_1": m.recall_at_1, "mle_m": m.mle, "medle_m": m.medle, "mhe_deg": m.mhe,
            "medhe_deg": m.medhe}[key]  # fmt: skip


@dataclass
class EvaluationReport:
    """Metrics over a split, overall and per city, with the per-sample errors behind them."""

    dataset: str
    predictions: str
    method: str
    split: str
    overall: MetricSet
    per_city: dict[str, MetricSet]
    errors: pd.DataFrame
    n_split: int
    n_ignored: int = 0
    failures: int | None = None
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    intervals: dict[str, Any] | None = None

    def interval(self, key: str) -> list[float] | None:
        """The confidence interval of one :data:`INTERVAL_METRICS` key (None without one)."""
        return None if self.intervals is None else self.intervals["metrics"].get(key)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/evaluation.schema.json``, kind ``localization``)."""
        return {
            **report_header("localization", self.dataset),
            "predictions": self.predictions,
            "method": self.method,
            "split": self.split,
            "n_split": self.n_split,
            "n_evaluated": self.overall.n,
            "n_ignored": self.n_ignored,
            "failures": self.failures,
            "definitions": {
                "lsr_radii_m": list(LSR_RADII_M),
                "hsr_radii_deg": list(HSR_RADII_DEG),
                "distance": "geodesic (pyproj Geod, WGS84) through each city's georeference",
                "recall_at_1": "same quadrant; an offset of 0 counts as right/bottom",
                "missing_heading_error_deg": MISSING_HEADING_ERROR_DEG,
            },
            "overall": self.overall.to_dict(),
            "per_city": {k: v.to_dict() for k, v in self.per_city.items()},
            "intervals": self.intervals,
            "notes": self.notes,
        }

    def interval_line(self) -> str:
        """The overall metrics with their intervals, one line (empty without intervals)."""
        if self.intervals is None:
            return ""
        iv = self.intervals
        cells = [
            f"{label} {format_interval(metric_value(self.overall, key), self.interval(key))}"
            for key, label in INTERVAL_METRICS.items()
            if metric_value(self.overall, key) is not None
        ]
        return (
            f"{100 * iv['confidence']:.0f}% intervals (cluster bootstrap over "
            f"{iv['n_clusters']} {iv['cluster']}s, {iv['replicates']} replicates): "
            + ", ".join(cells)
        )

    def to_markdown(self) -> str:
        """A Markdown table: overall and one row per city, every metric; then the overall
        metrics with their confidence intervals."""
        rows = [("overall", self.overall), *sorted(self.per_city.items())]
        line = self.interval_line()
        return metrics_markdown(rows, first="scope") + "\n" + (f"\n{line}\n" if line else "")

    def files(self) -> dict[str, str]:
        """The report's files: ``evaluation.json``, ``evaluation.md``, ``errors.csv``."""
        return {
            "evaluation.json": json_text(self.to_dict()),
            "evaluation.md": self.to_markdown(),
            "errors.csv": csv_text(self.errors),
        }


def _fmt(v: float | None, digits: int = 2) -> str:
    return DASH if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def metrics_markdown(rows: Iterable[tuple[str, MetricSet]], first: str = "method") -> str:
    """Markdown table with R@1, LSR@r, HSR@r, MLE, MedLE, MHE, MedHE and n per row."""
    head = (
        [first, "n", "R@1"]
        + [f"LSR@{r}" for r in LSR_RADII_M]
        + [f"HSR@{r}" for r in HSR_RADII_DEG]
        + ["MLE (m)", "MedLE (m)", "MHE (°)", "MedHE (°)"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, m in rows:
        cells = [name, str(m.n), _fmt(m.recall_at_1)]
        cells += [_fmt(m.lsr[r]) for r in LSR_RADII_M]
        cells += [_fmt(None if m.hsr is None else m.hsr[r]) for r in HSR_RADII_DEG]
        cells += [_fmt(m.mle), _fmt(m.medle), _fmt(m.mhe), _fmt(m.medhe)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate(
    dataset: EvalDataset | Path,
    predictions: pd.DataFrame,
    split: str = "test",
    *,
    method: str | None = None,
    source: str = "",
    partial: bool = False,
    view: str = "sat",
    bootstrap_seed: int = 0,
    replicates: int = REPLICATES,
) -> EvaluationReport:
    """Score predictions on a split of a dataset, overall and per city, with 95 % cluster
    bootstrap intervals of the overall metrics (:func:`localization_intervals`: blocks, or
    region cells for a region split; ``replicates`` 0 for none).

    Every sample of the split needs a prediction unless ``partial`` (then only the predicted
    ones are scored). Predictions for samples of other splits are ignored and counted;
    predictions for sample ids the dataset does not have are an error (wrong dataset). With
    ``view="uav"`` the split is its samples that have a UAV view (the others are counted in a
    note).
    """
    t0 = time.perf_counter()
    ds = dataset if isinstance(dataset, EvalDataset) else EvalDataset(Path(dataset))
    rows, skipped = ds.queries(split, view)
    n_split = len(rows)
    pred_ids = predictions["sample_id"].astype(str)
    known = set(ds.metadata["sample_id"].astype(str))
    unknown = pred_ids[~pred_ids.isin(known)]
    if len(unknown):
        raise DatasetError(
            f"{len(unknown)} prediction(s) name samples the dataset does not have "
            f"(e.g. '{unknown.iloc[0]}')",
            "evaluate against the dataset the predictions were made for",
        )
    in_split = rows["sample_id"].astype(str).isin(set(pred_ids))
    notes: list[str] = []
    if skipped:
        notes.append(
            f"view uav: {skipped} of {n_split + skipped} split samples have no UAV view and "
            "are not scored"
        )
    if not in_split.all():
        missing = rows["sample_id"][~in_split]
        if not partial:
            raise DatasetError(
                f"predictions cover {int(in_split.sum())} of {len(rows)} samples of split "
                f"'{split}' (missing e.g. '{missing.iloc[0]}')",
                "predict every sample of the split, or pass --partial to score only those given",
            )
        notes.append(f"partial: {len(missing)} of {len(rows)} split samples have no prediction")
        rows = rows[in_split]
    split_ids = set(rows["sample_id"].astype(str))
    ignored = int((~pred_ids.isin(split_ids)).sum())
    if ignored:
        notes.append(f"{ignored} prediction(s) for samples outside split '{split}' ignored")
    errors = sample_errors(ds, rows, predictions)
    overall = _metrics_of(errors)
    per_city = {str(c): _metrics_of(g) for c, g in errors.groupby("city_id", sort=True)}
    failures = int(errors["failed"].sum()) if "failed" in errors.columns else None
    if overall.heading_missing:
        notes.append(
            f"{overall.heading_missing} sample(s) without heading counted as "
            f"{MISSING_HEADING_ERROR_DEG:.0f} deg errors"
        )
    cell = ds.region_cell
    ivals = (
        localization_intervals(errors, cell, seed=bootstrap_seed, replicates=replicates)
        if replicates
        else None
    )
    if ivals is not None and ivals["n_clusters"] < FEW_CLUSTERS:
        notes.append(
            f"only {ivals['n_clusters']} {ivals['cluster']}(s): the intervals are rough, none "
            f"with one (a bootstrap needs about {FEW_CLUSTERS} or more independent clusters)"
        )
    return EvaluationReport(
        dataset=str(ds.root),
        predictions=source,
        method=method or (Path(source).stem if source else "predictions"),
        split=split,
        overall=overall,
        per_city=per_city,
        errors=errors,
        n_split=n_split,
        n_ignored=ignored,
        failures=failures,
        seconds=time.perf_counter() - t0,
        notes=notes,
        intervals=ivals,
    )
