"""Cluster-bootstrap intervals: exact replicate statistics, coverage on simulated clustered
errors with a known population mean, and the paired comparison of two methods."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data.evaluation import EvalDataset, evaluate
from bearing_data.evaluation.bootstrap import (
    _t_quantile,
    expanded_interval,
    replicate_means,
    replicate_medians,
    replicate_weights,
    resampling,
)
from bearing_data.evaluation.compare import compare_predictions
from bearing_data.evaluation.metrics import localization_intervals
from bearing_data.seeds import bootstrap_rng

from .conftest import ok
from .test_evaluation_commands import valid


def test_replicate_statistics_match_the_repeated_samples() -> None:
    """Each replicate's mean and median equal numpy's over the samples of the drawn
    clusters, each cluster's samples repeated as often as it was drawn."""
    rng = np.random.default_rng(3)
    clusters = rng.integers(0, 7, 60)
    clusters[:7] = np.arange(7)  # every cluster has a sample
    values = rng.gamma(2.0, 5.0, 60)
    res = resampling(list(clusters), unit="block", seed=1, replicates=40)
    assert res.weights.shape == (40, 7) and (res.weights.sum(axis=1) == 7).all()
    means, medians = replicate_means(values, res), replicate_medians(values, res)
    for b in range(40):
        drawn = np.repeat(np.arange(7), res.weights[b])
        pool = np.concatenate([values[clusters == k] for k in drawn])
        assert means[b] == pytest.approx(pool.mean())
        assert medians[b] == pytest.approx(np.median(pool))


def test_expanded_interval_quantiles() -> None:
    """The expansion uses Student's t: checked against scipy where it is installed, and the
    interval widens as the clusters get fewer."""
    stats = pytest.importorskip("scipy.stats")
    for dof, rel in ((3, 1e-2), (9, 2e-4), (39, 1e-5)):
        assert _t_quantile(0.975, dof) == pytest.approx(stats.t.ppf(0.975, dof), rel=rel)
    reps = np.random.default_rng(0).normal(0, 1, 20_000)
    widths = [np.diff(expanded_interval(reps, k))[0] for k in (5, 10, 40, 1000)]
    assert widths == sorted(widths, reverse=True)
    assert widths[-1] == pytest.approx(2 * 1.96, rel=0.03)


def test_replicates_are_seeded_and_shared_between_methods() -> None:
    a = replicate_weights(5, 10, bootstrap_rng(4, "localization"))
    assert (a == replicate_weights(5, 10, bootstrap_rng(4, "localization"))).all()
    assert (a != replicate_weights(5, 10, bootstrap_rng(5, "localization"))).any()
    assert (a != replicate_weights(5, 10, bootstrap_rng(4, "navigation"))).any()


def _simulated(rng: np.random.Generator, n_clusters: int, per: int, mu: float) -> pd.DataFrame:
    """Errors e = c * g: a cluster factor c ~ Gamma(4, 1/4) (mean 1, shared by a block's
    samples) times g ~ Exponential(mu), so the population mean is mu, and errors of one
    block are correlated."""
    c = rng.gamma(4.0, 0.25, n_clusters)
    block = np.repeat(np.arange(n_clusters), per)
    loc = c[block] * rng.exponential(mu, block.size)
    return pd.DataFrame({
        "city_id": "s1bc", "block_x": block % 8, "block_y": block // 8,
        "loc_error_m": loc, "heading_error_deg": np.minimum(loc, 180.0),
        "recall_hit": loc < mu,
    })  # fmt: skip


def test_intervals_cover_the_true_mean() -> None:
    """200 simulated evaluations of 40 blocks x 25 samples with known clustered errors: the
    95 % intervals of MLE and LSR@15 cover the population values in at least 90 % of them
    (a bootstrap over samples would cover far less: checked below)."""
    mu = 12.0
    big = np.random.default_rng(0)
    c = big.gamma(4.0, 0.25, 2_000_000)
    true_lsr15 = 100.0 * float(np.mean(c * big.exponential(mu, c.size) <= 15))
    rng = np.random.default_rng(2024)
    hits = {"mle_m": 0, "lsr_15": 0, "naive": 0}
    for i in range(200):
        errors = _simulated(rng, 40, 25, mu)
        iv = localization_intervals(errors, seed=i, replicates=400)
        assert iv["cluster"] == "block" and iv["n_clusters"] == 40
        lo, hi = iv["metrics"]["mle_m"]
        hits["mle_m"] += lo <= mu <= hi
        lo, hi = iv["metrics"]["lsr_15"]
        hits["lsr_15"] += lo <= true_lsr15 <= hi
        # the same bootstrap with every sample its own cluster ignores the correlation
        naive = resampling(list(range(len(errors))), unit="block", seed=i, replicates=400)
        reps = replicate_means(errors["loc_error_m"].to_numpy(), naive)
        lo, hi = np.percentile(reps, [2.5, 97.5])
        hits["naive"] += lo <= mu <= hi
    assert hits["mle_m"] >= 180 and hits["lsr_15"] >= 180, hits
    assert hits["naive"] < 170, hits


@pytest.fixture
def preds(sat_dataset: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Two methods on the test split: truth + 4 m noise (A) and truth + 8 m noise (B), both
    in units of 128 px at 0.25 m/px (32 m)."""
    test = EvalDataset(sat_dataset).split("test")
    rng = np.random.default_rng(5)
    frames = []
    for sigma_m in (4.0, 8.0):
        frames.append(pd.DataFrame({
            "sample_id": test["sample_id"].astype(str),
            "x_pred": test["x_norm"].astype(float) + rng.normal(0, sigma_m / 32, len(test)),
            "y_pred": test["y_norm"].astype(float) + rng.normal(0, sigma_m / 32, len(test)),
            "cos_pred": test["x_cosa"].astype(float), "sin_pred": test["y_sina"].astype(float),
        }))  # fmt: skip
    return frames[0], frames[1]


def test_evaluate_reports_block_intervals(
    sat_dataset: Path, preds: tuple[pd.DataFrame, pd.DataFrame]
) -> None:
    report = evaluate(sat_dataset, preds[0], "test")
    iv = report.to_dict()["intervals"]
    valid("evaluation", report.to_dict())
    test = EvalDataset(sat_dataset).split("test")
    assert iv["cluster"] == "block"
    assert iv["n_clusters"] == len(test.drop_duplicates(["city_id", "block_x", "block_y"]))
    for key, value in (("mle_m", report.overall.mle), ("medle_m", report.overall.medle),
                       ("recall_at_1", report.overall.recall_at_1)):  # fmt: skip
        lo, hi = iv["metrics"][key]
        assert lo <= value <= hi and lo < hi
    assert iv["metrics"]["mhe_deg"] == [0.0, 0.0]  # exact headings
    assert "95% intervals (cluster bootstrap over 9 blocks" in report.to_markdown()


def test_region_split_resamples_region_cells(
    sat_dataset: Path, tmp_path: Path, preds: tuple[pd.DataFrame, pd.DataFrame]
) -> None:
    root = tmp_path / "ds"
    shutil.copytree(sat_dataset, root)
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["split"] = {"strategy": "region", "cell": 2}
    (root / "manifest.json").write_text(json.dumps(manifest))
    iv = evaluate(root, preds[0], "test").intervals
    assert iv is not None and iv["cluster"] == "region cell"
    test = EvalDataset(root).split("test")
    cells = {(c, int(y) // 2, int(x) // 2)
             for c, x, y in zip(test.city_id, test.block_x, test.block_y, strict=True)}  # fmt: skip
    assert iv["n_clusters"] == len(cells) == 4


def test_paired_comparison(
    sat_dataset: Path, tmp_path: Path, preds: tuple[pd.DataFrame, pd.DataFrame]
) -> None:
    a, b = preds
    report = compare_predictions(sat_dataset, a, b, "test", methods=("a", "b"))
    doc = report.to_dict()
    valid("evaluation", doc)
    ea, eb = evaluate(sat_dataset, a, "test"), evaluate(sat_dataset, b, "test")
    assert doc["difference"]["mle_m"] == pytest.approx(ea.overall.mle - eb.overall.mle)
    lo, hi = doc["intervals"]["metrics"]["mle_m"]
    assert lo <= doc["difference"]["mle_m"] <= hi < 0  # A is better, and the interval says so
    # paired: narrower than what the two separate intervals allow
    sep = (ea.interval("mle_m")[1] - ea.interval("mle_m")[0]) + (  # type: ignore[index]
        eb.interval("mle_m")[1] - eb.interval("mle_m")[0]  # type: ignore[index]
    )
    assert hi - lo < sep
    assert doc["difference"]["mhe_deg"] == 0 and doc["intervals"]["metrics"]["mhe_deg"] == [0, 0]
    same = compare_predictions(sat_dataset, a, a.copy(), "test")
    assert same.intervals["metrics"]["mle_m"] == [0.0, 0.0]
    # through the CLI: two files, comparison.json/.md
    pa, pb = tmp_path / "a.csv", tmp_path / "b.csv"
    a.to_csv(pa, index=False)
    b.to_csv(pb, index=False)
    out = tmp_path / "cmp"
    result = ok("evaluate", sat_dataset, "--compare", pa, pb, "--out", out)
    assert "| MLE (m) |" in result.output and "paired samples" in result.output
    disk = json.loads((out / "comparison.json").read_text())
    valid("evaluation", disk)
    assert disk["kind"] == "comparison" and disk["methods"] == ["a", "b"]
    assert disk["intervals"]["metrics"]["mle_m"] == pytest.approx([lo, hi])
