"""Inference: predict -> evaluate through the CLI, and predict_table with the run's config."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

torch = pytest.importorskip("torch")

from bearing_data.model import (  # noqa: E402
    SampleTable,
    load_run,
    predict_table,
)

from .conftest import ok  # noqa: E402

torch.set_num_threads(2)


def test_predict_evaluate_round_trip_from_the_cli(
    trained_run: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    pred = tmp_path / "pred.csv"
    ok("predict", trained_run, tiny_dataset, "--split", "test", "--out", pred)
    df = pd.read_csv(pred)
    assert list(df.columns[:5]) == ["sample_id", "x_pred", "y_pred", "cos_pred", "sin_pred"]
    meta = pd.read_csv(tiny_dataset / "metadata.csv")
    assert sorted(df["sample_id"]) == sorted(meta.loc[meta["split"] == "test", "sample_id"])
    ok("evaluate", tiny_dataset, pred, "--split", "test", "--out", tmp_path / "ev")
    report = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert report["overall"]["n"] == len(df)
    assert report["overall"]["mle_m"] is not None and report["overall"]["mhe_deg"] is not None


def test_predict_table_uses_the_run_config(trained_run: Path, tiny_dataset: Path) -> None:
    loaded = load_run(trained_run)
    df, seconds = predict_table(loaded, SampleTable.from_source(tiny_dataset, "val"))
    assert len(df) == 6 and seconds > 0 and {"psg_x", "psg_y"} <= set(df.columns)
