"""The predictions file format: round trip, the schema checks, Parquet."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.evaluation import read_predictions, write_predictions


def test_predictions_round_trip_and_checks(tmp_path: Path) -> None:
    df = pd.DataFrame({
        "sample_id": ["ab_b00_00_s000", "ab_b00_00_s001"], "x_pred": [0.5, -1.0],
        "y_pred": [0.0, 2.5], "cos_pred": [math.nan, 1.0], "sin_pred": [math.nan, 0.0],
        "failed": [True, False],
    })  # fmt: skip
    path = write_predictions(df, tmp_path / "p.csv")
    back = read_predictions(path)
    assert back["sample_id"].tolist() == df["sample_id"].tolist()
    assert np.isnan(back["cos_pred"].iloc[0]) and back["cos_pred"].iloc[1] == 1.0
    assert back["failed"].tolist() == [True, False]
    # heading columns may be left out entirely (match-to-tile)
    df[["sample_id", "x_pred", "y_pred"]].to_csv(tmp_path / "m2t.csv", index=False)
    assert read_predictions(tmp_path / "m2t.csv")["sin_pred"].isna().all()
    broken = {
        "lack column": df.drop(columns="y_pred"),
        "repeat sample_id": pd.concat([df, df]),
        "only one of cos_pred/sin_pred": df.assign(sin_pred=[0.1, 0.0]),
        "not finite": df.assign(x_pred=[math.nan, 0.0]),
    }
    for message, frame in broken.items():
        frame.to_csv(tmp_path / "bad.csv", index=False)
        with pytest.raises(DatasetError, match=message):
            read_predictions(tmp_path / "bad.csv")
    with pytest.raises(ParameterError, match=r"csv nor \.parquet"):
        write_predictions(df, tmp_path / "p.txt")


def test_predictions_parquet(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    df = pd.DataFrame({"sample_id": ["ab_b00_00_s000"], "x_pred": [0.5], "y_pred": [0.0],
                       "cos_pred": [1.0], "sin_pred": [0.0]})  # fmt: skip
    back = read_predictions(write_predictions(df, tmp_path / "p.parquet"))
    assert back["x_pred"].tolist() == [0.5]
