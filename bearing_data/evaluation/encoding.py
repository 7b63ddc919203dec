"""Text forms of the evaluator's outputs: JSON without NaN, deterministic CSV, report headers.

The evaluator's JSON is the standard library's (indent 2, ASCII, NaN and infinities as null),
kept as it was published; :mod:`.reports` writes every file.
"""

from __future__ import annotations

import json
import math
from typing import Any

import pandas as pd

from bearing_data import __version__
from bearing_data.io.tables import table_to_csv

__all__ = ["REPORT_SCHEMA_VERSION", "csv_text", "finite", "json_text", "report_header", "safe_name"]

#: ``schema_version`` of every report (``schemas/evaluation.schema.json``).
REPORT_SCHEMA_VERSION = "1.0"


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


def report_header(kind: str, dataset: str) -> dict[str, Any]:
    """The first keys of every report's JSON: schema version, kind, tool version, dataset."""
    return {
        "schema_version": REPORT_SCHEMA_VERSION,
        "kind": kind,
        "bearing_data_version": __version__,
        "dataset": dataset,
    }


def safe_name(method: str) -> str:
    """A localizer name as a file-name part (``oracle+noise`` -> ``oracle_noise``)."""
    return method.replace("+", "_").replace(":", "_").replace("/", "_")
