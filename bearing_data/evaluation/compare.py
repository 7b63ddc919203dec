"""``evaluate --compare A B``: the paired difference of two methods on the same samples.

Both predictions files are scored as ``evaluate`` scores them (every check included); the
difference A - B of each metric of :data:`~.metrics.INTERVAL_METRICS` is computed on the
samples both cover, and its 95 % interval from replicates that resample the clusters (blocks,
region cells for region splits) jointly for both methods: each replicate draws the same
clusters for A and B, so what the two share (hard ground, easy ground) cancels in the
difference and the interval is far narrower than two separate intervals suggest.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data.errors import DatasetError

from .bootstrap import (
    CONFIDENCE,
    REPLICATES,
    format_interval,
    intervals,
    resampling,
    sample_clusters,
)
from .dataset import EvalDataset
from .encoding import json_text, report_header
from .metrics import (
    INTERVAL_METRICS,
    MetricSet,
    compute_metrics,
    evaluate,
    interval_columns,
    metric_value,
)

__all__ = ["ComparisonReport", "compare_predictions"]


def _metrics(errors: pd.DataFrame) -> MetricSet:
    return compute_metrics(
        errors["loc_error_m"].to_numpy(), errors["heading_error_deg"].to_numpy(),
        errors["recall_hit"].to_numpy(),
    )  # fmt: skip


@dataclass
class ComparisonReport:
    """Two methods' metrics on their common samples and the paired difference A - B."""

    dataset: str
    split: str
    methods: tuple[str, str]
    sources: tuple[str, str]
    a: MetricSet
    b: MetricSet
    intervals: dict[str, Any]
    notes: list[str] = field(default_factory=list)

    def difference(self, key: str) -> float | None:
        va, vb = metric_value(self.a, key), metric_value(self.b, key)
        return None if va is None or vb is None else va - vb

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/evaluation.schema.json``, kind ``comparison``)."""
        return {
            **report_header("comparison", self.dataset),
            "split": self.split,
            "methods": list(self.methods),
            "predictions": list(self.sources),
            "n_paired": self.a.n,
            "a": self.a.to_dict(),
            "b": self.b.to_dict(),
            "difference": {k: self.difference(k) for k in INTERVAL_METRICS},
            "intervals": self.intervals,
            "notes": self.notes,
        }

    def to_markdown(self) -> str:
        """Metric, A, B and A - B with its interval."""
        a, b = self.methods
        iv = self.intervals
        lines = [
            f"| metric | {a} | {b} | {a} - {b} [{100 * iv['confidence']:.0f}% interval] |",
            "|---|---|---|---|",
        ]
        for key, label in INTERVAL_METRICS.items():
            lines.append(
                f"| {label} | {format_interval(metric_value(self.a, key), None)} | "
                f"{format_interval(metric_value(self.b, key), None)} | "
                f"{format_interval(self.difference(key), iv['metrics'][key])} |"
            )
        lines.append(
            f"\n{self.a.n} paired samples; intervals: paired expanded-percentile bootstrap over "
            f"{iv['n_clusters']} {iv['cluster']}s, {iv['replicates']} replicates, seed "
            f"{iv['seed']}. An interval that excludes 0 separates the methods."
        )
        return "\n".join(lines) + "\n"

    def files(self) -> dict[str, str]:
        """``comparison.json`` and ``comparison.md``."""
        return {"comparison.json": json_text(self.to_dict()), "comparison.md": self.to_markdown()}


def compare_predictions(
    dataset: EvalDataset | Path,
    preds_a: pd.DataFrame,
    preds_b: pd.DataFrame,
    split: str = "test",
    *,
    methods: tuple[str, str] = ("A", "B"),
    sources: tuple[str, str] = ("", ""),
    partial: bool = False,
    view: str = "sat",
    bootstrap_seed: int = 0,
    replicates: int = REPLICATES,
) -> ComparisonReport:
    """Score two predictions tables on a split and their paired difference A - B."""
    ds = dataset if isinstance(dataset, EvalDataset) else EvalDataset(Path(dataset))
    ra, rb = (
        evaluate(ds, p, split, method=m, partial=partial, view=view, replicates=0)
        for p, m in ((preds_a, methods[0]), (preds_b, methods[1]))
    )
    ea = ra.errors.set_index("sample_id", drop=False)
    eb = rb.errors.set_index("sample_id", drop=False)
    common = ea.index[ea.index.isin(eb.index)]
    if not len(common):
        raise DatasetError(
            f"'{sources[0] or methods[0]}' and '{sources[1] or methods[1]}' share no sample",
            "compare predictions of the same samples",
        )
    ea, eb = ea.loc[common].reset_index(drop=True), eb.loc[common].reset_index(drop=True)
    notes = [*ra.notes, *rb.notes]
    if len(common) < max(len(ra.errors), len(rb.errors)):
        notes.append(f"paired on the {len(common)} samples both methods predicted")
    keys, unit = sample_clusters(ea, ds.region_cell)
    res = resampling(keys, unit=unit, seed=bootstrap_seed, replicates=max(replicates, 1))
    diff = intervals(interval_columns(ea), res, CONFIDENCE, minus=interval_columns(eb))
    return ComparisonReport(
        dataset=str(ds.root),
        split=split,
        methods=methods,
        sources=sources,
        a=_metrics(ea),
        b=_metrics(eb),
        intervals={**res.describe(), "metrics": diff},
        notes=notes,
    )
