"""Confidence intervals by the cluster bootstrap: resample spatial clusters, not samples.

Samples of one block (or one region cell) share their ground, so their errors are not
independent; a bootstrap over samples would give intervals far too narrow (the 7,500 test
samples of the 90K region split are 3 cells). Each replicate draws the K clusters (blocks;
region cells for region splits; routes for navigation) with replacement, ``K`` draws, and
computes the metric over the samples of the drawn clusters, each as often as drawn
(:func:`replicate_weights`). The interval is the expanded percentile interval of the
replicates (:func:`expanded_interval`: the plain 2.5 % and 97.5 % percentiles are too narrow
with few clusters). With fewer than about 5 clusters no bootstrap interval is reliable
(reports say so). Two methods scored on the same samples with the same seed get
the same replicates (:func:`bearing_data.seeds.bootstrap_rng`), so their difference is
resampled jointly (paired). Everything is vectorised: a replicate is a row of cluster counts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from bearing_data.errors import ParameterError
from bearing_data.seeds import bootstrap_rng

__all__ = [
    "CONFIDENCE",
    "REPLICATES",
    "Resampling",
    "expanded_interval",
    "format_interval",
    "intervals",
    "percentile_interval",
    "replicate_means",
    "replicate_medians",
    "replicate_weights",
    "resampling",
    "sample_clusters",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
CONFIDENCE = 0.95
REPLICATES = 1000
#: Below this many clusters a report notes that its intervals are rough.
FEW_CLUSTERS = 5
#: Replicates whose per-sample weights are expanded at once for the weighted medians.
_MEDIAN_CHUNK = 32


def replicate_weights(n_clusters: int, replicates: int, rng: np.random.Generator) -> IntArray:
    """(replicates, n_clusters) counts: how often each cluster is drawn in each replicate
    (``n_clusters`` draws with replacement)."""
    if n_clusters < 1 or replicates < 1:
        raise ParameterError("a bootstrap needs at least one cluster and one replicate")
    probs = np.full(n_clusters, 1.0 / n_clusters)
    return np.asarray(rng.multinomial(n_clusters, probs, size=replicates), dtype=np.int64)


@dataclass(frozen=True)
class Resampling:
    """Each sample's cluster (0..K-1) and the replicates' cluster counts (B, K)."""

    clusters: IntArray
    weights: IntArray
    unit: str
    seed: int

    @property
    def n_clusters(self) -> int:
        return int(self.weights.shape[1])

    @property
    def replicates(self) -> int:
        return int(self.weights.shape[0])

    def describe(self, confidence: float = CONFIDENCE) -> dict[str, Any]:
        """How the intervals were drawn (the ``intervals`` header of a report)."""
        return {
            "confidence": confidence,
            "method": "expanded percentile cluster bootstrap (Hesterberg 2015)",
            "cluster": self.unit,
            "n_clusters": self.n_clusters,
            "replicates": self.replicates,
            "seed": self.seed,
        }


def resampling(
    keys: Sequence[Any],
    *,
    unit: str,
    seed: int = 0,
    stream: str = "localization",
    replicates: int = REPLICATES,
) -> Resampling:
    """The resampling of samples whose cluster keys are ``keys`` (any hashable per sample),
    its replicates drawn from ``bootstrap_rng(seed, stream)``."""
    codes, uniques = pd.factorize(pd.Series(list(keys), dtype=object), sort=True)
    weights = replicate_weights(len(uniques), replicates, bootstrap_rng(seed, stream))
    return Resampling(np.asarray(codes, dtype=np.int64), weights, unit, seed)


def sample_clusters(errors: pd.DataFrame, cell: int | None) -> tuple[list[Any], str]:
    """Cluster keys of per-sample rows (``city_id``, ``block_x``, ``block_y``): their block,
    or with ``cell`` their region cell of ``cell`` x ``cell`` blocks."""
    city = errors["city_id"].astype(str).to_numpy()
    bx = errors["block_x"].to_numpy(np.int64)
    by = errors["block_y"].to_numpy(np.int64)
    if cell:
        return list(zip(city, by // cell, bx // cell, strict=True)), "region cell"
    return list(zip(city, by, bx, strict=True)), "block"


def replicate_means(values: ArrayLike, res: Resampling) -> FloatArray:
    """The mean of ``values`` in every replicate (B,)."""
    v = np.asarray(values, dtype=np.float64)
    k = res.n_clusters
    sums = np.bincount(res.clusters, weights=v, minlength=k)
    counts = np.bincount(res.clusters, minlength=k).astype(np.float64)
    w = res.weights.astype(np.float64)
    return np.asarray((w @ sums) / (w @ counts), dtype=np.float64)


def replicate_medians(values: ArrayLike, res: Resampling) -> FloatArray:
    """The median of ``values`` in every replicate (B,), as ``numpy.median`` of the samples
    repeated as often as their cluster was drawn (the mean of the two middle ones when even)."""
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(v, kind="stable")
    sv, sc = v[order], res.clusters[order]
    out = np.empty(res.replicates)
    for start in range(0, res.replicates, _MEDIAN_CHUNK):
        w = res.weights[start : start + _MEDIAN_CHUNK][:, sc]
        cum = np.cumsum(w, axis=1)
        total = cum[:, -1]
        lo = np.argmax(cum >= ((total + 1) // 2)[:, None], axis=1)
        hi = np.argmax(cum >= (total // 2 + 1)[:, None], axis=1)
        out[start : start + len(w)] = 0.5 * (sv[lo] + sv[hi])
    return out


def percentile_interval(reps: ArrayLike, confidence: float = CONFIDENCE) -> list[float]:
    """The plain percentile interval ``[lo, hi]`` of bootstrap replicates."""
    tail = 100.0 * (1.0 - confidence) / 2.0
    lo, hi = np.percentile(np.asarray(reps, dtype=np.float64), [tail, 100.0 - tail])
    return [float(lo), float(hi)]


def _t_quantile(p: float, dof: int) -> float:
    """Student's t quantile by the Cornish-Fisher expansion in 1/dof (at 0.975: 3 % below the
    exact value at dof 2, 0.7 % at dof 3, 0.01 % at dof 9)."""
    z = NormalDist().inv_cdf(p)
    return (
        z
        + (z**3 + z) / (4 * dof)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * dof**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * dof**3)
    )


def expanded_interval(
    reps: ArrayLike, n_clusters: int, confidence: float = CONFIDENCE
) -> list[float]:
    """The expanded percentile interval (Hesterberg 2015): the replicates' percentiles at
    ``Phi(+-sqrt(K / (K - 1)) t_{K-1})`` instead of ``Phi(+-z)``, which undoes the bootstrap's
    narrowness with few clusters K (at K = 40, 0.975 becomes 0.982; at K = 10, 0.993).
    On skewed clustered errors it covers the true mean in 93 % (K = 40) and 94 % (K = 10) of
    simulated evaluations where the plain percentile interval covers 91 %."""
    r = np.asarray(reps, dtype=np.float64)
    if n_clusters < 2:
        return [float(r.min()), float(r.max())]
    z = math.sqrt(n_clusters / (n_clusters - 1)) * _t_quantile((1 + confidence) / 2, n_clusters - 1)
    tail = 100.0 * NormalDist().cdf(-z)
    lo, hi = np.percentile(r, [tail, 100.0 - tail])
    return [float(lo), float(hi)]


#: A statistic of a resampling: per-sample values -> one value per replicate.
Statistic = Callable[[ArrayLike, Resampling], FloatArray]
STATISTICS: Mapping[str, Statistic] = {"mean": replicate_means, "median": replicate_medians}


def intervals(
    columns: Mapping[str, tuple[ArrayLike | None, str]],
    res: Resampling,
    confidence: float = CONFIDENCE,
    minus: Mapping[str, tuple[ArrayLike | None, str]] | None = None,
) -> dict[str, list[float] | None]:
    """Interval (:func:`expanded_interval`) of each named statistic (``(values, 'mean' |
    'median')``; values None, or a single cluster, gives None); with ``minus``, of the
    paired difference of the statistic of ``columns`` minus that of ``minus`` on the same
    replicates."""
    out: dict[str, list[float] | None] = {}
    for name, (values, kind) in columns.items():
        other = None if minus is None else minus[name][0]
        if values is None or (minus is not None and other is None) or res.n_clusters < 2:
            out[name] = None
            continue
        reps = STATISTICS[kind](values, res)
        if other is not None:
            reps = reps - STATISTICS[kind](other, res)
        out[name] = expanded_interval(reps, res.n_clusters, confidence)
    return out


def format_interval(value: float | None, interval: Sequence[float] | None, digits: int = 2) -> str:
    """``14.30 [13.10, 15.60]``: a value and its interval (the value alone without one)."""
    if value is None:
        return "—"
    text = f"{value:.{digits}f}"
    if interval is None:
        return text
    return f"{text} [{interval[0]:.{digits}f}, {interval[1]:.{digits}f}]"
