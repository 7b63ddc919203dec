"""Text forms of the evaluator's outputs: JSON without NaN, deterministic CSV."""

from __future__ import annotations

import json
import math
from typing import Any

import pandas as pd

from bearing_data.io.tables import table_to_csv

__all__ = ["csv_text", "finite", "json_text"]


def finite(obj: Any) -> Any:
    """The object with non-finite floats replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def json_text(obj: Any) -> str:
    """Indented JSON text (NaN and infinities as null) with a trailing newline."""
    return json.dumps(finite(obj), indent=2, allow_nan=False) + "\n"


def csv_text(df: pd.DataFrame) -> str:
    """CSV text with shortest round-trip floats (:func:`bearing_data.io.tables.table_to_csv`)."""
    return table_to_csv(df)
