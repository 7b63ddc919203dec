"""CSV tables against a *row* schema: column set and order, vectorised cell checks, ids."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from jsonschema import Draft202012Validator
from numpy.typing import NDArray

from bearing_data.schemas import load_schema

__all__ = ["TableIssue", "read_csv_table", "table_issues", "validate_csv", "validate_table"]


_ANNOTATIONS = frozenset({"title", "description", "default", "examples", "$comment"})
_BOUNDS: dict[str, tuple[Callable[[Any, float], Any], str, str]] = {
    "minimum": (lambda s, b: s < b, "is less than the minimum of", ">="),
    "maximum": (lambda s, b: s > b, "is greater than the maximum of", "<="),
    "exclusiveMinimum": (lambda s, b: s <= b, "is less than or equal to the minimum of", ">"),
    "exclusiveMaximum": (lambda s, b: s >= b, "is greater than or equal to the maximum of", "<"),
}
_NUMBER_KEYS = frozenset({"type", *_BOUNDS})
_VECTORISED = {"number": _NUMBER_KEYS, "integer": _NUMBER_KEYS, "string": {"type", "pattern"}}
_NO_ROWS: NDArray[np.intp] = np.zeros(0, dtype=np.intp)


def _shown(value: Any) -> str:
    return repr(value.item() if isinstance(value, np.generic) else value)


@dataclass(frozen=True)
class TableIssue:
    """One failing rule of a table: the column set (``kind`` "columns"), a cell rule ("cells")
    or uniqueness ("unique"), with the failing rows (positions from 0) and their values."""

    kind: str
    column: str
    problem: str
    expected: str
    rows: NDArray[np.intp] = field(default_factory=lambda: _NO_ROWS)
    values: pd.Series | None = None
    show_value: bool = True

    def found(self, row: int) -> str:
        """The offending value of one failing row, as written in messages."""
        if self.values is None:
            return self.problem
        shown = _shown(self.values.iloc[row])
        return f"{shown} {self.problem}" if self.show_value else f"{shown}: {self.problem}"

    def message(self) -> str:
        """The one-line message of :func:`validate_table` (first failing row, and how many)."""
        if self.values is None or not len(self.rows):
            return self.problem
        i, n = int(self.rows[0]), len(self.rows)
        more = f" (and {n - 1} more rows)" if n > 1 else ""
        what = f"{_shown(self.values.iloc[i])} {self.problem}" if self.show_value else self.problem
        return f"row {i}: {self.column}: {what}{more}"


def _cells(col: str, series: pd.Series, mask: Any, problem: str, expected: str) -> list[TableIssue]:
    """The issue of the rows where ``mask`` is true, or none."""
    rows = np.flatnonzero(np.asarray(mask, dtype=bool))
    if not len(rows):
        return []
    return [TableIssue("cells", col, problem, expected, rows, series)]


def _empty_ok(sub: Mapping[str, Any]) -> bool:
    """Whether a string column's schema accepts the empty string (an empty CSV cell)."""
    return "minLength" not in sub and re.search(sub.get("pattern", ""), "") is not None


def _check_column(schema: Mapping[str, Any], col: str, series: pd.Series) -> list[TableIssue]:
    """Vectorised checks of one column against its property schema, in jsonschema's words."""
    sub = schema["properties"][col]
    kind = sub.get("type")
    keys = {k for k in sub if k not in _ANNOTATIONS and not k.startswith("x-")}
    if not isinstance(kind, str) or not keys <= _VECTORISED.get(kind, set()):
        return _check_column_slow(schema, col, series)
    null = series.isna().to_numpy()
    if kind == "string":
        out = [] if _empty_ok(sub) else _cells(col, series, null, "is missing", "a string")
        codes, uniques = pd.factorize(series)  # each distinct value is looked at once
        pattern = sub.get("pattern", "")
        search = re.compile(pattern).search
        is_str = np.array([isinstance(u, str) for u in uniques] + [True])  # code -1: missing
        hits = np.array([not isinstance(u, str) or bool(search(u)) for u in uniques] + [True])
        out += _cells(col, series, ~is_str[codes], "is not of type 'string'", "a string")
        if sub.get("x-format") == "json":
            parses = np.array([not isinstance(u, str) or _is_json(u) for u in uniques] + [True])
            out += _cells(col, series, ~parses[codes], "is not JSON text", "JSON text or ''")
        expected = f"a string matching {pattern!r}"
        return out + _cells(col, series, ~hits[codes], f"does not match {pattern!r}", expected)
    out = _cells(col, series, null, f"is missing (the column needs a {kind})", f"a {kind}")
    vals = pd.to_numeric(series, errors="coerce").to_numpy(dtype=float, copy=True)
    if series.dtype == object or pd.api.types.is_bool_dtype(series):
        vals[series.map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(dtype=bool)] = np.nan
    finite = np.isfinite(vals)
    out += _cells(col, series, ~null & np.isnan(vals), f"is not of type '{kind}'", f"a {kind}")
    out += _cells(col, series, np.isinf(vals), "is not a finite number", "a finite number")
    if kind == "integer":
        fraction = np.where(finite, vals, 0) % 1 != 0
        out += _cells(col, series, fraction, "is not of type 'integer'", "an integer")
    for key, (bad, words, sign) in _BOUNDS.items():
        if key in sub:
            mask = finite & bad(vals, float(sub[key]))
            out += _cells(col, series, mask, f"{words} {sub[key]}", f"{sign} {sub[key]}")
    return out


def _is_json(text: str) -> bool:
    if text == "":
        return True
    try:
        json.loads(text)
    except ValueError:
        return False
    return True


def _check_column_slow(schema: Mapping[str, Any], col: str, series: pd.Series) -> list[TableIssue]:
    """jsonschema over the column's distinct values, for keywords without a vectorised form."""
    check = Draft202012Validator({"$defs": schema.get("$defs", {}), **schema["properties"][col]})
    message: dict[str, str | None] = {}
    rows: dict[str, list[int]] = {}
    for i, v in enumerate(series.astype(object).tolist()):
        v = None if isinstance(v, float) and math.isnan(v) else v
        key = repr(v)  # tells 1, 1.0 and True apart
        if key not in message:
            err = next(iter(check.iter_errors(v)), None)
            message[key] = None if err is None else err.message
        if (msg := message[key]) is not None:
            rows.setdefault(msg, []).append(i)
    expected = "valid against the column's schema"
    return [
        TableIssue("cells", col, msg, expected, np.array(r, np.intp), series, show_value=False)
        for msg, r in rows.items()
    ]


def table_issues(
    schema_name: str, df: pd.DataFrame, *, max_issues: int | None = None
) -> list[TableIssue]:
    """Every failing rule of a table against a row schema: column set and order, cells, ids.

    With ``max_issues`` the column checks stop once more than that many rules failed.
    """
    schema = load_schema(schema_name)
    required: list[str] = list(schema["x-columns"])
    optional: list[str] = list(schema.get("x-optional-columns", []))
    present = [str(c) for c in df.columns]
    out: list[TableIssue] = []

    def columns(problem: str, expected: str) -> None:
        out.append(TableIssue("columns", "", problem, expected))

    dupes = sorted({c for c in present if present.count(c) > 1})
    if dupes:
        columns(f"duplicate column(s) {', '.join(dupes)}", "each column once")
    missing = [c for c in required if c not in present]
    if missing:
        columns(f"missing column(s) {', '.join(missing)}", f"columns {', '.join(required)}")
    extra = [c for c in present if c not in required and c not in optional]
    if extra:
        known = ", ".join(required + optional)
        columns(f"unknown column(s) {', '.join(extra)} (expected: {', '.join(required)})", known)
    got = [c for c in present if c in required]
    want = [c for c in required if c in present]
    if got != want:
        columns(
            f"columns out of order: expected {', '.join(want)}; got {', '.join(got)}",
            ", ".join(want),
        )
    last_core = max((i for i, c in enumerate(present) if c in required), default=-1)
    early = [c for c in present[:last_core] if c in optional]
    if early:
        columns(
            f"columns out of order: optional column(s) {', '.join(early)} before the core columns",
            "optional columns after the core columns",
        )
    for col in dict.fromkeys(c for c in present if c in schema["properties"] and c not in dupes):
        out.extend(_check_column(schema, col, df[col]))
        if max_issues is not None and len(out) > max_issues:
            break
    for col in schema.get("x-unique", []):
        if col in present and col not in dupes and (max_issues is None or len(out) <= max_issues):
            dup = np.flatnonzero(df[col].duplicated(keep="first").to_numpy())
            if len(dup):
                out.append(
                    TableIssue(
                        "unique",
                        col,
                        "is not unique (it appears in an earlier row)",
                        "a value no other row has",
                        dup,
                        df[col],
                    )
                )
    return out


def validate_table(schema_name: str, df: pd.DataFrame, *, max_errors: int = 20) -> list[str]:
    """Errors of a table against a row schema: column set and order, then every column.

    Rows are numbered from 0 (the first data row); each failing rule is reported once, with
    the first offending row and how many more rows fail it.
    """
    errors = [issue.message() for issue in table_issues(schema_name, df, max_issues=max_errors)]
    if len(errors) > max_errors:
        errors = [*errors[:max_errors], f"... more errors not shown (max_errors={max_errors})"]
    return errors


def read_csv_table(schema_name: str, path: Path) -> pd.DataFrame:
    """A CSV table read for checking against a row schema: string columns kept as text, an
    empty cell read as missing. Raises ``ValueError`` when it is not CSV."""
    props = load_schema(schema_name)["properties"]
    types = {col: sub.get("type") for col, sub in props.items()}
    text = [c for c, t in types.items() if t == "string" or (isinstance(t, list) and "string" in t)]
    try:
        return pd.read_csv(
            path, dtype=dict.fromkeys(text, str), keep_default_na=False, na_values=[""]
        )
    except pd.errors.ParserError as exc:
        raise ValueError(str(exc)) from exc


def validate_csv(schema_name: str, path: Path, *, max_errors: int = 20) -> list[str]:
    """Read a CSV table (string columns kept as text) and check it with :func:`validate_table`."""
    if not path.is_file():
        return [f"file is missing: {path}"]
    try:
        df = read_csv_table(schema_name, path)
    except ValueError as exc:
        return [f"cannot be read as CSV: {exc}"]
    return validate_table(schema_name, df, max_errors=max_errors)
