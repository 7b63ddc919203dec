"""The paper's metrics on hand-computed cases, quadrant edge cases and heading wrap-around
(the predictions file format: test_predictions.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.evaluation import (
    EvalDataset,
    compute_metrics,
    evaluate,
    heading_errors_deg,
    localization_errors_m,
    quadrant,
    recall_hits,
)
from bearing_data.geometry import heading_to_vector

from .conftest import build_dataset


def vec(headings: list[float]) -> tuple[np.ndarray, np.ndarray]:
    c, s = heading_to_vector(np.asarray(headings, float))
    return np.asarray(c), np.asarray(s)


# ----------------------------------------------------------------------------- per sample
def test_quadrant_slots_and_zero_rule() -> None:
    # p1 top-left, p2 top-right, p3 bottom-left, p4 bottom-right (image frame, y down)
    assert quadrant([-0.5, 0.5, -0.5, 0.5], [-0.5, -0.5, 0.5, 0.5]).tolist() == [0, 1, 2, 3]
    # 0 belongs to the right/bottom tile, like the pixel u = cx belongs to the tile at cx
    assert quadrant([0.0, -0.0, -1e-12, 0.0], [0.0, 0.0, 0.0, -1e-12]).tolist() == [3, 3, 2, 1]


def test_recall_hits_four_samples() -> None:
    x = [0.5, -0.5, 0.0, -0.2]
    y = [0.5, 0.5, -0.3, -0.2]
    xp = [0.1, 0.5, 0.0, -0.2]  # hit, wrong column, hit (0 == 0 side), hit
    yp = [0.9, 0.5, -0.1, 0.0]  # ..., ..., ..., miss: 0 is bottom, truth is top
    assert recall_hits(x, y, xp, yp).tolist() == [True, False, True, False]


def test_heading_errors_four_samples_with_wrap_around() -> None:
    ct, st = vec([0.0, 90.0, 359.0, 180.0])
    cp, sp = vec([10.0, 75.0, 1.0, 0.0])
    err = heading_errors_deg(ct, st, cp, sp)
    np.testing.assert_allclose(err, [10.0, 15.0, 2.0, 180.0], atol=1e-9)
    # vectors of any length; 0/360 are the same heading
    err2 = heading_errors_deg(*vec([0.0, 350.0]), np.array([3.0, 0.0]), np.array([0.0, -0.5]))
    np.testing.assert_allclose(err2, [0.0, 100.0], atol=1e-9)  # (0, -1) is heading 90
    c360, s360 = vec([360.0])
    assert heading_errors_deg(*vec([0.0]), c360, s360)[0] == pytest.approx(0.0, abs=1e-9)


def test_heading_errors_missing_prediction_is_nan() -> None:
    ct, st = vec([0.0, 0.0, 0.0])
    err = heading_errors_deg(ct, st, [math.nan, 0.0, 1.0], [math.nan, 0.0, 0.0])
    assert np.isnan(err[0]) and np.isnan(err[1]) and err[2] == pytest.approx(0.0)


# ----------------------------------------------------------------------------- aggregates
def test_compute_metrics_four_samples() -> None:
    m = compute_metrics([3.0, 12.0, 16.0, 40.0], [2.0, 14.0, 30.0, 180.0],
                        [True, False, True, True])  # fmt: skip
    assert m.n == 4
    assert m.recall_at_1 == 75.0
    assert m.lsr == {5: 25.0, 10: 25.0, 15: 50.0, 20: 75.0, 25: 75.0, 30: 75.0}
    assert m.hsr == {5: 25.0, 10: 25.0, 15: 50.0, 20: 50.0, 25: 50.0, 30: 75.0}
    assert m.mle == pytest.approx(17.75)
    assert m.medle == pytest.approx(14.0)
    assert m.mhe == pytest.approx(56.5)
    assert m.medhe == pytest.approx(22.0)
    assert m.heading_missing == 0


def test_radius_is_inclusive() -> None:
    m = compute_metrics([5.0, 15.0, 30.0, 30.0001], [5.0, 15.0, 30.0, 31.0], [True] * 4)
    assert m.lsr[5] == 25.0 and m.lsr[15] == 50.0 and m.lsr[30] == 75.0
    assert m.hsr is not None and m.hsr[30] == 75.0


def test_no_heading_gives_dashes_and_partial_heading_is_penalised() -> None:
    none = compute_metrics([1.0, 2.0, 3.0, 4.0], [math.nan] * 4, [True] * 4)
    assert none.hsr is None and none.mhe is None and none.medhe is None
    assert none.heading_missing == 0
    some = compute_metrics([1.0, 2.0, 3.0, 4.0], [10.0, math.nan, 20.0, 30.0], [True] * 4)
    assert some.heading_missing == 1
    assert some.mhe == pytest.approx((10 + 180 + 20 + 30) / 4)
    assert some.hsr is not None and some.hsr[30] == 75.0


def test_no_samples_is_an_error() -> None:
    with pytest.raises(DatasetError, match="no samples"):
        compute_metrics([], [], [])


# ----------------------------------------------------------------------------- on a dataset
def truth_predictions(rows: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({
        "sample_id": rows["sample_id"].astype(str),
        "x_pred": rows["x_norm"], "y_pred": rows["y_norm"],
        "cos_pred": rows["x_cosa"], "sin_pred": rows["y_sina"],
    })  # fmt: skip


def test_exact_predictions_score_perfectly(sat_dataset: Path) -> None:
    ds = EvalDataset(sat_dataset)
    rows = ds.split("test")
    report = evaluate(ds, truth_predictions(rows), "test")
    m = report.overall
    assert m.n == len(rows) == 630
    assert m.recall_at_1 == 100.0 and m.lsr[5] == 100.0
    assert m.hsr is not None and m.hsr[5] == 100.0
    assert m.mle < 1e-6 and m.mhe is not None and m.mhe < 1e-6
    assert set(report.per_city) == {"e1bc"}
    assert report.per_city["e1bc"] == m


def test_metres_come_from_each_citys_georeference(sat_dataset: Path, tmp_path: Path) -> None:
    """The same pixel offset is twice as many metres on a 0.5 m/px city."""
    coarse = build_dataset(tmp_path / "coarse", size=512, per_block=4, gsd=0.5, city="c2bc")
    errs = {}
    for root in (sat_dataset, coarse):
        ds = EvalDataset(root)
        rows = ds.split("all").head(4)
        dx = 40.0 / ds.city(str(rows["city_id"].iloc[0])).norm_unit  # 40 px to the east
        err, up, _ = localization_errors_m(ds, rows, rows["x_norm"] + dx, rows["y_norm"])
        geo = ds.city(str(rows["city_id"].iloc[0])).georef
        expect = geo.distances(rows[["u", "v"]].to_numpy(), np.column_stack([up, rows["v"]]))
        np.testing.assert_allclose(err, expect, rtol=1e-12)
        np.testing.assert_allclose(up, rows["u"] + 40.0, atol=1e-9)
        errs[root] = float(err.mean())
    assert errs[sat_dataset] == pytest.approx(10.0, rel=2e-3)  # true metres, not 0.25 x 40
    assert errs[coarse] / errs[sat_dataset] == pytest.approx(2.0, rel=2e-3)


def test_missing_unknown_and_out_of_split_predictions(sat_dataset: Path) -> None:
    ds = EvalDataset(sat_dataset)
    test = ds.split("test")
    full = truth_predictions(ds.split("all"))
    report = evaluate(ds, full, "test")
    assert report.n_ignored == 900 - 630 and report.overall.n == 630
    with pytest.raises(DatasetError, match="--partial"):
        evaluate(ds, truth_predictions(test.head(10)), "test")
    part = evaluate(ds, truth_predictions(test.head(10)), "test", partial=True)
    assert part.overall.n == 10 and part.notes
    bad = truth_predictions(test.head(3))
    bad.loc[0, "sample_id"] = "zzbc_b00_00_s000"
    with pytest.raises(DatasetError, match="does not have"):
        evaluate(ds, bad, "test", partial=True)


def test_missing_split_column_is_one_clear_error(sat_dataset: Path, tmp_path: Path) -> None:
    root = build_dataset(tmp_path / "nosplit", size=512, per_block=2)
    meta = pd.read_csv(root / "metadata.csv", dtype={"city_id": str}).drop(columns="split")
    meta.to_csv(root / "metadata.csv", index=False)
    ds = EvalDataset(root)
    with pytest.raises(DatasetError, match="bearing-data split") as info:
        ds.split("test")
    assert "--split all" in str(info.value) and "\n" not in str(info.value)
    assert len(ds.split("all")) == 2  # one block of a 512 px city
    with pytest.raises(ParameterError):
        ds.split("testing")
