"""The predictions file: what any localizer writes and the evaluator reads.

One row per sample (``schemas/predictions.schema.json``):

* ``sample_id`` -- the sample of ``metadata.csv`` the row answers;
* ``x_pred``, ``y_pred`` -- the predicted position as an image-frame offset (x right, y down)
  from the centre of the sample's block, in units of the dataset's ``norm_unit_px`` (T/2,
  128 px for 256 px tiles): the same frame and unit as ``x_norm``/``y_norm``;
* ``cos_pred``, ``sin_pred`` -- the predicted heading vector ``(cos theta, sin theta)`` with
  ``theta = (360 - heading_deg) % 360`` (the frame of ``x_cosa``/``y_sina``); any length, empty
  (NaN) or absent for localizers without heading;
* any further columns are kept as extras (e.g. ``failed``, ``n_inliers``).

CSV (``.csv``) or Parquet (``.parquet``, needs pyarrow or fastparquet); written by
:func:`bearing_data.evaluation.reports.write_predictions`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from bearing_data.errors import DatasetError, ParameterError

from .localizer import Prediction

__all__ = [
    "PREDICTION_COLUMNS",
    "check_predictions",
    "predictions_frame",
    "predictions_suffix",
    "read_predictions",
    "require_parquet",
]

#: Required columns of a predictions file, in order.
PREDICTION_COLUMNS: tuple[str, ...] = ("sample_id", "x_pred", "y_pred", "cos_pred", "sin_pred")
_SUFFIXES = (".csv", ".parquet")


def predictions_suffix(path: Path) -> str:
    """The file's suffix, ``.csv`` or ``.parquet``; any other is refused."""
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise ParameterError(
            f"predictions file '{path}' is neither .csv nor .parquet", "name it like pred.csv"
        )
    return suffix


def predictions_frame(sample_ids: Sequence[str], preds: Sequence[Prediction]) -> pd.DataFrame:
    """A predictions table from sample ids and :class:`Prediction` objects (extras as columns)."""
    base = {
        "sample_id": [str(s) for s in sample_ids],
        "x_pred": [p.x for p in preds],
        "y_pred": [p.y for p in preds],
        "cos_pred": [p.cos for p in preds],
        "sin_pred": [p.sin for p in preds],
    }
    df = pd.DataFrame(base)
    keys: list[str] = []
    for p in preds:
        keys.extend(k for k in p.extra if k not in keys)
    for k in keys:
        if k in PREDICTION_COLUMNS:
            raise ParameterError(f"prediction extra '{k}' clashes with a required column")
        df[k] = [p.extra.get(k) for p in preds]
    return df


def require_parquet() -> None:
    """Refuse Parquet, naming the package to install, when no Parquet engine is installed."""
    for mod in ("pyarrow", "fastparquet"):
        try:
            __import__(mod)
            return
        except ImportError:
            continue
    raise ParameterError(
        "Parquet needs the package pyarrow (or fastparquet), which is not installed",
        "install it with: pip install pyarrow, or use a .csv predictions file",
    )


def read_predictions(path: Path) -> pd.DataFrame:
    """Read and check a predictions file; heading columns are added as NaN when absent."""
    suffix = predictions_suffix(path)
    if not path.is_file():
        raise DatasetError(f"predictions file '{path}' is missing", "write it first")
    if suffix == ".csv":
        try:
            df = pd.read_csv(path, dtype={"sample_id": str}, keep_default_na=False, na_values=[""])
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise DatasetError(f"cannot read predictions '{path}': {exc}") from exc
    else:
        require_parquet()
        df = pd.read_parquet(path)
    for col in ("cos_pred", "sin_pred"):
        if col not in df.columns:
            df[col] = np.nan
    check_predictions(df, str(path))
    df["sample_id"] = df["sample_id"].astype(str)
    return df


def check_predictions(df: pd.DataFrame, where: str) -> None:
    """One-line errors for a predictions table that does not follow the schema."""
    missing = [c for c in PREDICTION_COLUMNS if c not in df.columns]
    if missing:
        raise DatasetError(
            f"predictions '{where}' lack column(s) {', '.join(missing)}",
            f"write the columns {', '.join(PREDICTION_COLUMNS)} "
            "(see schemas/predictions.schema.json)",
        )
    ids = df["sample_id"]
    if ids.isna().any() or (ids.astype(str).str.len() == 0).any():
        raise DatasetError(f"predictions '{where}' have rows without a sample_id")
    dup = ids[ids.duplicated()]
    if len(dup):
        raise DatasetError(
            f"predictions '{where}' repeat sample_id '{dup.iloc[0]}' ({len(dup)} duplicates)",
            "write one row per sample",
        )
    for col in PREDICTION_COLUMNS[1:]:
        try:
            df[col] = pd.to_numeric(df[col]).astype(np.float64)
        except (ValueError, TypeError) as exc:
            raise DatasetError(f"predictions '{where}': column {col} is not numeric") from exc
    pos = df[["x_pred", "y_pred"]].to_numpy()
    if not np.isfinite(pos).all():
        bad = df["sample_id"].iloc[int(np.flatnonzero(~np.isfinite(pos).all(axis=1))[0])]
        raise DatasetError(
            f"predictions '{where}': x_pred/y_pred are empty or not finite for '{bad}'",
            "every sample needs a position (a fallback such as the block centre, 0, 0)",
        )
    head = df[["cos_pred", "sin_pred"]].to_numpy()
    finite = np.isfinite(head)
    half = finite[:, 0] != finite[:, 1]
    if half.any():
        bad = df["sample_id"].iloc[int(np.flatnonzero(half)[0])]
        raise DatasetError(
            f"predictions '{where}': only one of cos_pred/sin_pred is given for '{bad}'",
            "give both or leave both empty",
        )
