"""Baselines on a built satellite-view dataset: m2t-oracle against its analytic values,
feature-matching accuracy, retrieval, oracle+noise calibration, and the plug-in registry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bearing_data.errors import ParameterError
from bearing_data.evaluation import (
    LOCALIZERS,
    BaseLocalizer,
    BlockContext,
    EvalDataset,
    Localizer,
    Prediction,
    evaluate,
    make_localizer,
    predict_rows,
    register_localizer,
    run_baseline,
    subsample,
)
from bearing_data.evaluation.baselines import corner_distance_cdf, m2t_oracle_expectation

Z = 4.0  # tolerance in standard errors


def quadrant_side_m(ds: EvalDataset) -> float:
    """Ground side of one quadrant of the sampling area (128 px) in true metres."""
    info = ds.city("e1bc")
    return info.grid.half * info.georef.gsd


def test_corner_distance_formulas_match_monte_carlo() -> None:
    rng = np.random.default_rng(0)
    pts = rng.random((400_000, 2))
    d = np.hypot(pts[:, 0], pts[:, 1])
    exp = m2t_oracle_expectation(1.0, radii=(1,))
    assert exp["mle_m"] == pytest.approx(0.76520, abs=1e-5)
    assert d.mean() == pytest.approx(exp["mle_m"], abs=2e-3)
    assert np.median(d) == pytest.approx(exp["medle_m"], abs=2e-3)
    for r in (0.3, 0.9, 1.0, 1.2, 1.4):
        assert np.mean(d <= r) == pytest.approx(corner_distance_cdf(r, 1.0), abs=3e-3)
    assert corner_distance_cdf(2.0, 1.0) == 1.0 and corner_distance_cdf(0.0, 1.0) == 0.0


def test_m2t_oracle_matches_the_analytic_values(ds: EvalDataset) -> None:
    preds, stats = run_baseline("m2t-oracle", ds, "test")
    report = evaluate(ds, preds, "test", method="m2t-oracle")
    m = report.overall
    n = m.n
    assert n == 630 and stats.n == 630
    assert m.recall_at_1 == 100.0
    assert m.hsr is None and m.mhe is None  # no heading: "—"
    assert "| — |" in report.to_markdown()
    a = quadrant_side_m(ds)  # 128 px x 0.25 m = 32 m
    assert a == pytest.approx(32.0, rel=1e-3)
    exp = m2t_oracle_expectation(a)
    assert exp["mle_m"] == pytest.approx(24.49, abs=0.01)
    assert exp["lsr"][15] == pytest.approx(100 * math.pi * 15**2 / (4 * a * a))
    sd = float(report.errors["loc_error_m"].std())
    assert abs(m.mle - exp["mle_m"]) < Z * sd / math.sqrt(n)
    for r, p in exp["lsr"].items():
        se = 100 * math.sqrt(p / 100 * (1 - p / 100) / n)
        assert abs(m.lsr[r] - p) < Z * se + 1e-9, (r, m.lsr[r], p)


def test_feature_matching_on_satellite_crops_is_accurate(ds: EvalDataset) -> None:
    rows = subsample(ds.split("test"), 45)
    preds, stats = predict_rows(make_localizer("feature-matching"), ds, rows)
    report = evaluate(ds, preds, "test", partial=True)
    m = report.overall
    assert stats.failures is not None and report.failures == stats.failures
    assert stats.failures <= 2  # reported, and rare on satellite crops
    assert m.medle < 2.0 and m.lsr[5] > 90.0
    assert m.medhe is not None and m.medhe < 2.0
    assert m.recall_at_1 > 90.0
    assert {"failed", "n_matches", "n_inliers"} <= set(preds.columns)


def test_feature_matching_failure_falls_back_to_the_block_centre(ds: EvalDataset) -> None:
    fm = make_localizer("feature-matching")
    ctx = ds.block_context("e1bc", ds.city("e1bc").grid.blocks()[0])
    flat = np.full((256, 256, 3), 128, np.uint8)  # no keypoints at all
    p = fm.predict(flat, ctx)
    assert (p.x, p.y) == (0.0, 0.0) and not p.has_heading and p.extra["failed"] is True


def test_m2t_retrieval_beats_chance_and_has_no_heading(ds: EvalDataset) -> None:
    rows = subsample(ds.split("test"), 120)
    preds, _ = predict_rows(make_localizer("m2t-retrieval"), ds, rows)
    m = evaluate(ds, preds, "test", partial=True).overall
    assert m.recall_at_1 > 40.0  # chance is 25 %
    assert m.hsr is None
    assert set(np.abs(preds["x_pred"]).round(9)) == {1.0}  # always a tile centre


def test_oracle_noise_is_calibrated(ds: EvalDataset) -> None:
    rows = ds.split("all")
    exact, _ = predict_rows(make_localizer("oracle+noise"), ds, rows)
    m0 = evaluate(ds, exact, "all").overall
    assert m0.mle < 1e-6 and m0.mhe is not None and m0.mhe < 1e-6
    noisy, _ = predict_rows(make_localizer("oracle+noise", sigma_m=4.0, sigma_deg=10.0), ds, rows)
    m = evaluate(ds, noisy, "all").overall
    # radial error of an isotropic Gaussian is Rayleigh: mean sigma * sqrt(pi / 2)
    assert m.mle == pytest.approx(4.0 * math.sqrt(math.pi / 2), rel=0.08)
    # |N(0, 10)| has mean 10 * sqrt(2 / pi)
    assert m.mhe == pytest.approx(10.0 * math.sqrt(2 / math.pi), rel=0.08)


class _Spy(BaseLocalizer):
    name = "spy"
    has_heading = True
    uses_images = True
    uses_truth = False

    def __init__(self, bias: float = 0.0) -> None:
        self.bias = bias
        self.seen: list[BlockContext] = []

    def predict(self, query_bgr: np.ndarray, block: BlockContext) -> Prediction:
        assert query_bgr.shape == (256, 256, 3) and block.tiles is not None
        assert block.mosaic.shape == (512, 512, 3)
        self.seen.append(block)
        return Prediction(self.bias, 0.0, 1.0, 0.0)


def test_plugin_registry_and_interface(ds: EvalDataset) -> None:
    register_localizer("spy-test", _Spy, replace=True)
    try:
        loc = make_localizer("spy-test", bias=0.25)
        assert isinstance(loc, Localizer)
        preds, stats = predict_rows(loc, ds, ds.split("test").head(5))
        assert stats.n == 5 and preds["x_pred"].tolist() == [0.25] * 5
        assert all(b.truth is None for b in loc.seen)  # a real localizer never sees the truth
        with pytest.raises(ParameterError, match="already registered"):
            register_localizer("spy-test", lambda: _Spy())
    finally:
        LOCALIZERS.pop("spy-test", None)
    assert isinstance(make_localizer(f"{__name__}:_Spy"), _Spy)  # module:attribute
    with pytest.raises(ParameterError, match="unknown localizer"):
        make_localizer("no-such-model")
    with pytest.raises(ParameterError, match="bad parameters"):
        make_localizer("oracle+noise", sigma_x=3)
    assert {"m2t-oracle", "m2t-retrieval", "feature-matching", "oracle+noise"} <= set(LOCALIZERS)


class _Picky(_Spy):
    """A localizer that refuses every dataset but one (as bearing-uav refuses another split)."""

    def check_dataset(self, root: Path) -> None:
        if root.name != "the-one":
            raise ParameterError(f"not trained for '{root.name}'")


def test_make_localizer_hands_the_dataset_to_check_dataset(tmp_path: Path) -> None:
    name = f"{__name__}:_Picky"
    assert isinstance(make_localizer(name), _Picky)  # no dataset given: nothing to check
    assert isinstance(make_localizer(name, for_dataset=tmp_path / "the-one"), _Picky)
    with pytest.raises(ParameterError, match="not trained for 'other'"):
        make_localizer(name, for_dataset=tmp_path / "other")
    assert isinstance(make_localizer(f"{__name__}:_Spy", for_dataset=tmp_path), _Spy)
