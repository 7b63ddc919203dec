"""Validation of a dataset: its JSON documents and tables against ``schemas/``, and the whole
dataset's integrity through named checks.

Schema checks (one-line messages; an empty list means valid):

* :func:`validate_json` checks one document with ``jsonschema`` (plus: no NaN/Infinity, and
  top-level properties marked ``x-schema`` are checked against that schema too).
* :func:`validate_table` checks a table against a *row* schema: the required core columns in
  their ``x-columns`` order, known ``x-optional-columns`` after them in any order, then every
  column with vectorised pandas operations for ``type`` number, integer or string with
  ``minimum``/``maximum``/``exclusive*``/``pattern``, and ``x-unique``. A column using other
  keywords is checked by ``jsonschema`` over its distinct values. An empty CSV cell of a string
  column is the empty string: it is an error only where the schema rejects ``""``.
* :func:`validate_sample_jsons` checks many per-sample JSON files: ``fastjsonschema`` (the
  schema compiled once to Python code) answers valid/invalid fast; only rejected files go
  through ``jsonschema`` for the messages. Name and label consistency (file name vs
  ``sample_id``, ``x_uccs = x_norm`` ...) is checked as well.
* :func:`validate_dataset` runs these over every document and table of a dataset.

Integrity (:func:`check_dataset`, the ``bearing-data validate`` command) runs every check of
:data:`CHECKS` and returns a :class:`ValidationReport` of :class:`Finding` values, each naming
the check, the file or row, and the found and expected values.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Protocol

import cv2
import fastjsonschema
import numpy as np
import pandas as pd
from jsonschema import Draft202012Validator
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.errors import BearingDataError, DatasetError, OutputPathError
from bearing_data.geometry import (
    BlockIndex,
    GridSpec,
    TileIndex,
    angle_difference,
    heading_to_theta,
    wrap_degrees,
)
from bearing_data.georef import Georeference
from bearing_data.output import STAGING_PREFIX, safe_relpath
from bearing_data.parallel import Scheduler, executor
from bearing_data.schemas import describe_error, load_schema, validator

__all__ = [
    "CHECKS",
    "Finding",
    "ValidationReport",
    "check_dataset",
    "validate_csv",
    "validate_dataset",
    "validate_json",
    "validate_sample_jsons",
    "validate_table",
]

ProgressFn = Callable[[int], None]

# ----------------------------------------------------------------------------- JSON documents


def _where(path: Sequence[str | int]) -> str:
    """A location in the style of :func:`bearing_data.schemas.describe_error`."""
    parts: list[str] = []
    for p in path:
        parts.append(f"[{p}]" if isinstance(p, int) else (f".{p}" if parts else str(p)))
    return "".join(parts) or "top level"


def _non_finite(obj: Any, path: tuple[str | int, ...] = ()) -> Iterator[str]:
    """Messages for NaN / Infinity anywhere in a decoded document (JSON has neither)."""
    if isinstance(obj, float):
        if not math.isfinite(obj):
            yield f"{_where(path)}: {obj} is not a finite number (JSON has no NaN or Infinity)"
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _non_finite(v, (*path, str(k)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _non_finite(v, (*path, i))


def _nested(schema_name: str) -> dict[str, str]:
    """Top-level properties checked against another schema too (``x-schema``), by name."""
    props = load_schema(schema_name).get("properties", {})
    return {k: s["x-schema"] for k, s in props.items() if isinstance(s, dict) and "x-schema" in s}


def validate_json(schema_name: str, obj: Any) -> list[str]:
    """One-line errors of ``obj`` against ``schemas/{schema_name}.schema.json``."""
    errors = [describe_error(e) for e in validator(schema_name).iter_errors(obj)]
    errors.extend(_non_finite(obj))
    for key, inner in _nested(schema_name).items():
        if isinstance(obj, dict) and isinstance(obj.get(key), dict):
            for err in validator(inner).iter_errors(obj[key]):
                err.path.appendleft(key)
                errors.append(describe_error(err))
    return errors


# ----------------------------------------------------------------------------- fast gate

_DRAFT7 = "http://json-schema.org/draft-07/schema#"
_NOT_IN_DRAFT7 = frozenset(
    {"$anchor", "$dynamicAnchor", "$dynamicRef", "dependentRequired", "dependentSchemas",
     "unevaluatedItems", "unevaluatedProperties", "minContains", "maxContains"}
)  # fmt: skip
_SCHEMA_MAPS = frozenset({"properties", "patternProperties", "$defs", "definitions"})
_PLAIN_VALUES = frozenset({"const", "enum", "default", "examples"})  # JSON values, not schemas


def _draft7(schema: Any) -> Any:
    """``schema`` (2020-12) in the draft-7 terms fastjsonschema reads, with the same meaning.

    2020-12 ``prefixItems`` + ``items`` are draft 7's array ``items`` + ``additionalItems``, and
    draft 7 ignores keywords beside ``$ref``, so ``$ref`` moves into an ``allOf``. Keywords that
    draft 7 has no form for are refused.
    """
    if isinstance(schema, list):
        return [_draft7(s) for s in schema]
    if not isinstance(schema, dict):
        return schema
    if _NOT_IN_DRAFT7 & schema.keys():
        raise ValueError(f"no draft-7 form for {sorted(_NOT_IN_DRAFT7 & schema.keys())}")
    out = {
        k: {n: _draft7(s) for n, s in v.items()} if k in _SCHEMA_MAPS
        else v if k in _PLAIN_VALUES else _draft7(v)
        for k, v in schema.items()
    }  # fmt: skip
    if "prefixItems" in out:
        out["additionalItems"] = out.pop("items", True)
        out["items"] = out.pop("prefixItems")
    if "$ref" in out and len(out) > 1:
        ref = {"$ref": out.pop("$ref")}
        out["allOf"] = [ref, *out.get("allOf", [])]
    return out


@cache
def _fast_schema(schema_name: str) -> Callable[[Any], str | None]:
    """fastjsonschema's verdict on a document (``x-schema`` properties included): ``None`` or
    a one-line reason. NaN/Infinity are not looked for (see :func:`_fast_reject`)."""
    draft7 = {**_draft7(load_schema(schema_name)), "$schema": _DRAFT7}
    check = fastjsonschema.compile(draft7, use_default=False)  # a gate fills in no defaults
    nested = {key: _fast_schema(inner) for key, inner in _nested(schema_name).items()}

    def reject(doc: Any) -> str | None:
        try:
            check(doc)
        except fastjsonschema.JsonSchemaValueException as exc:
            return exc.message
        inner_docs = ((f, doc.get(k)) for k, f in nested.items()) if isinstance(doc, dict) else ()
        return next((bad for f, d in inner_docs if isinstance(d, dict) and (bad := f(d))), None)

    return reject


@cache
def _fast_reject(schema_name: str) -> Callable[[Any], str | None]:
    """A fast gate: ``None`` where :func:`validate_json` finds no error, else a one-line reason.

    ``fastjsonschema`` does the schema; NaN/Infinity and ``x-schema`` properties are checked as
    in :func:`validate_json`. One known difference: fastjsonschema reads a pattern's ``$`` as
    the end of the string (ECMA 262), jsonschema (Python ``re``) also before a final newline.
    """
    schema = _fast_schema(schema_name)

    def reject(doc: Any) -> str | None:
        why = schema(doc)
        return why if why is not None else next(_non_finite(doc), None)

    return reject


class _NonFiniteError(ValueError):
    """NaN or Infinity met while parsing (JSON has neither)."""


def _refuse_constant(name: str) -> Any:
    raise _NonFiniteError(name)


def _loads(data: bytes) -> tuple[Any, bool]:
    """A parsed JSON document and whether it is free of NaN/Infinity (seen while parsing, so
    no second walk over the document is needed)."""
    try:
        return json.loads(data, parse_constant=_refuse_constant), True
    except _NonFiniteError:
        return json.loads(data), False


# ----------------------------------------------------------------------------- sample JSONs

_TOL = 1e-9


@dataclass(frozen=True)
class _Issue:
    """One problem of a document: its check, its one-line message, found and expected values."""

    check: str
    message: str
    found: str
    expected: str


def _read_json(root: Path, rel: str) -> tuple[Any, list[str]]:
    try:
        return json.loads((root / rel).read_text()), []
    except OSError as exc:
        return None, [f"{rel}: cannot be read ({exc.strerror or exc})"]
    except ValueError as exc:
        return None, [f"{rel}: not valid JSON ({exc})"]


def _sample_consistency(rel: str, doc: dict[str, Any]) -> list[_Issue]:
    """Name and label consistency of a schema-valid per-sample JSON."""
    out: list[_Issue] = []
    sid = doc["sample_id"]
    stem = rel.rsplit("/", 1)[-1].removesuffix(".json")
    if stem != sid:
        out.append(
            _Issue(
                "ids.sample",
                f"sample_id '{sid}' does not match the file name '{stem}.json'",
                f"sample_id {sid!r}",
                f"{stem!r} (the file name)",
            )
        )
    if not doc["image"].startswith(sid + "."):
        out.append(
            _Issue(
                "ids.sample",
                f"image '{doc['image']}' is not named after sample_id '{sid}'",
                f"image {doc['image']!r}",
                f"'{sid}.<ext>'",
            )
        )
    folder = rel.rsplit("/", 1)[0] if "/" in rel else ""
    beside = f"{folder}/{doc['image']}" if folder else doc["image"]
    if doc["image_path"] != beside:
        out.append(
            _Issue(
                "ids.sample",
                f"image_path '{doc['image_path']}' is not beside the JSON ({rel})",
                f"image_path {doc['image_path']!r}",
                repr(beside),
            )
        )
    prefix = f"{doc['city_id']}_b{int(doc['block_x']):02d}_{int(doc['block_y']):02d}_s"
    if not sid.startswith(prefix) or int(sid[len(prefix) :]) != doc["sample_index"]:
        want = f"{prefix}{int(doc['sample_index']):03d}"
        out.append(
            _Issue(
                "ids.sample",
                f"sample_id '{sid}' disagrees with city_id/block_x/block_y/sample_index",
                f"sample_id {sid!r}",
                repr(want),
            )
        )
    lab = doc["labels"]
    if abs(lab["x_uccs"] - lab["x_norm"]) > _TOL or abs(lab["y_uccs"] + lab["y_norm"]) > _TOL:
        out.append(
            _Issue(
                "labels.norm",
                "labels.x_uccs/y_uccs are not (x_norm, -y_norm)",
                f"(x_uccs, y_uccs) = ({lab['x_uccs']!r}, {lab['y_uccs']!r})",
                f"({lab['x_norm']!r}, {-lab['y_norm']!r})",
            )
        )
    theta = (360.0 - doc["heading_deg"]) % 360.0
    d = abs(theta - doc["theta_deg"]) % 360.0
    if min(d, 360.0 - d) > 1e-6:
        out.append(
            _Issue(
                "labels.theta",
                f"theta_deg {doc['theta_deg']} is not (360 - heading_deg) % 360 = {theta}",
                f"theta_deg {doc['theta_deg']!r}",
                f"{theta!r} ((360 - heading_deg) % 360)",
            )
        )
    rad = math.radians(doc["theta_deg"])
    cos, sin = math.cos(rad), math.sin(rad)
    if abs(lab["x_cosa"] - cos) > 1e-6 or abs(lab["y_sina"] - sin) > 1e-6:
        out.append(
            _Issue(
                "labels.theta",
                "labels.x_cosa/y_sina are not (cos, sin) of theta_deg",
                f"(x_cosa, y_sina) = ({lab['x_cosa']!r}, {lab['y_sina']!r})",
                f"({cos!r}, {sin!r})",
            )
        )
    return out


def _sample_issues(rel: str, doc: Any, *, finite: bool = False) -> list[_Issue]:
    """Schema (fast gate, jsonschema for the words) and consistency problems of a sample JSON
    (``finite``: the caller knows it holds no NaN/Infinity)."""
    why = (_fast_schema if finite else _fast_reject)("sample")(doc)
    if why is None:
        return _sample_consistency(rel, doc)
    messages = validate_json("sample", doc) or [f"{why} (fastjsonschema)"]
    return [_Issue("schema.sample", m, m, "valid against sample.schema.json") for m in messages]


def validate_sample_jsons(
    root: Path,
    paths: Iterable[str],
    *,
    progress: ProgressFn | None = None,
    max_errors: int | None = None,
) -> list[str]:
    """Errors of many per-sample JSON files (dataset-relative ``paths``), each prefixed by path.

    ``progress`` receives the number of files checked since its last call.
    """
    errors: list[str] = []
    pending = 0
    for rel in paths:
        pending += 1
        if progress is not None and pending >= 1000:
            progress(pending)
            pending = 0
        doc, found = _read_json(root, rel)
        if not found:
            found = [f"{rel}: {issue.message}" for issue in _sample_issues(rel, doc)]
        errors += found
        if max_errors is not None and len(errors) >= max_errors:
            errors = errors[:max_errors]
            errors.append(f"stopped after {max_errors} errors")
            break
    if progress is not None and pending:
        progress(pending)
    return errors


# ----------------------------------------------------------------------------- tables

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


# ----------------------------------------------------------------------------- whole dataset


def validate_dataset(
    root: Path, *, progress: ProgressFn | None = None, max_errors: int = 20
) -> list[str]:
    """Schema errors of a whole dataset: manifest, city records and sidecars, tables, sample
    JSONs (:func:`check_dataset` runs every integrity check besides)."""
    errors: list[str] = []
    manifest, errs = _read_json(root, layout.MANIFEST)
    errors += errs or [f"{layout.MANIFEST}: {m}" for m in validate_json("manifest", manifest)]
    for rec_path in sorted((root / "cities").glob("*/city.json")):
        rel = rec_path.relative_to(root).as_posix()
        record, errs = _read_json(root, rel)
        errors += errs or [f"{rel}: {m}" for m in validate_json("city", record)]
        sidecar = record.get("sidecar") if isinstance(record, dict) else None
        if isinstance(sidecar, str):
            side, errs = _read_json(root, sidecar)
            errors += errs or [f"{sidecar}: {m}" for m in validate_json("sidecar", side)]
    for name, schema in ((layout.TILES_TABLE, "tiles"), (layout.BLOCKS_TABLE, "blocks")):
        errors += [f"{name}: {m}" for m in validate_csv(schema, root / name, max_errors=max_errors)]
    meta_path = root / layout.METADATA
    if meta_path.is_file():
        errors += [
            f"{layout.METADATA}: {m}"
            for m in validate_csv("metadata", meta_path, max_errors=max_errors)
        ]
        meta = pd.read_csv(meta_path, dtype=str, keep_default_na=False)
        if "json_path" in meta.columns:
            errors += validate_sample_jsons(root, meta["json_path"], progress=progress)
    return errors


# ----------------------------------------------------------------------------- integrity checks

#: Every check :func:`check_dataset` runs, by stable name, with what it verifies.
CHECKS: dict[str, str] = {
    "schema.manifest": "manifest.json against manifest.schema.json (and its recipe)",
    "schema.city": "cities/*/city.json against city.schema.json; the georeference opens",
    "schema.sidecar": "cities/*/rsi.json against sidecar.schema.json",
    "schema.tiles": "tiles.csv cells: types, ranges, patterns",
    "schema.blocks": "blocks.csv cells: types, ranges, patterns",
    "schema.metadata": "metadata.csv cells: types, ranges, patterns (core and optional columns)",
    "schema.sample": "every per-sample JSON against sample.schema.json",
    "columns": "table columns: the core ones in order, known optional ones after, none twice",
    "ids.unique": "no sample, tile or block id twice in its table or split file",
    "ids.sample": "sample ids, file names and JSON names agree with city, block and index",
    "ids.city": "every row's city has cities/{id}/city.json, filed under its own id",
    "labels.norm": "x_norm, y_norm inside the sampling area; x_uccs = x_norm, y_uccs = -y_norm",
    "labels.vector_norm": "x_cosa^2 + y_sina^2 = 1 within 1e-6",
    "labels.theta": "theta = (360 - heading_deg) % 360 and (x_cosa, y_sina) = (cos, sin)(theta)",
    "labels.recomputed": "x_norm, y_norm from (u, v) and the block centre (1e-9); "
    "true_heading_deg from the georeference (1e-6 deg)",
    "labels.lonlat": "lon/lat = pixel (u, v) through the city's georeference within 1e-6 deg",
    "tiles.block": "block indices inside the city's grid; p1..p4 paths are the block's tiles",
    "tiles.grid": "tiles.csv and blocks.csv ids, bounds, centres and lon/lat match the grid",
    "samples.match": "every per-sample JSON agrees with its metadata.csv row",
    "paths.escape": "no path is absolute, has a drive, a backslash or '..', or links outside",
    "files.exist": "every referenced file and every file manifest.json lists exists",
    "files.size": "every listed file has the size manifest.json records",
    "files.format": "image header and trailer bytes (JPEG SOI/EOI, PNG signature/IEND, TIFF)",
    "files.decode": "--deep: every image decodes, at the size its table says",
    "manifest.checksum": "the sha256 of every listed file matches manifest.json",
    "manifest.counts": "manifest counts and per-city sizes match the tables and city records",
    "manifest.listed": "every file on disk and every referenced file is in manifest.json",
    "splits.disjoint": "no sample in two of splits/{train,val,test}.csv",
    "splits.complete": "the split files hold exactly the samples that are not excluded",
    "splits.consistent": "split files agree with metadata.csv's split column",
    "internal": "a check that could not run to completion (a bug or unreadable input)",
}

_SPLIT_CHECKS = ("splits.disjoint", "splits.complete", "splits.consistent")
_SPLITS_DIR = "splits"
_SPLIT_NAMES = ("train", "val", "test")
_VARIANT_TABLES = "weather/*/metadata.csv"
#: metadata.csv columns that name files (the last two optional).
_PATH_COLUMNS = (
    "p1_path", "p2_path", "p3_path", "p4_path", "sat_path", "target_path", "json_path",
    "uav_path", "weather_path",
)  # fmt: skip
_LONLAT_TOL = 1e-6
_HEADING_TOL = 1e-6


class ProgressSink(Protocol):
    """Where :func:`check_dataset` reports progress (``bearing_data.build.Progress`` fits)."""

    def start(self, description: str, total: int) -> None: ...

    def advance(self, n: int = 1) -> None: ...


@dataclass(frozen=True)
class Finding:
    """One failed check: which check, where (file, or table and row), found and expected."""

    check: str
    location: str
    found: str
    expected: str

    @property
    def message(self) -> str:
        """One line naming the location, the check, and found vs expected."""
        return f"{self.location}: {self.check}: found {self.found}; expected {self.expected}"

    def to_dict(self) -> dict[str, str]:
        return asdict(self)


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`check_dataset` found: findings listed up to ``max_errors``, the count of
    every check's findings (all of them), which checks ran, and how long it took."""

    root: str
    findings: tuple[Finding, ...]
    counts: Mapping[str, int]
    checks: tuple[str, ...]
    seconds: float
    deep: bool
    max_errors: int
    stats: Mapping[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no check found anything."""
        return self.total == 0

    @property
    def total(self) -> int:
        """Findings of all checks, listed or not."""
        return sum(self.counts.values())

    def status(self, check: str) -> str:
        """``pass``, ``fail`` or ``skip`` (not run: ``--deep`` only, or nothing to check)."""
        if self.counts.get(check):
            return "fail"
        return "pass" if check in self.checks else "skip"

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data (``bearing-data validate --json``)."""
        names = [*CHECKS, *sorted(set(self.counts) - set(CHECKS))]
        return {
            "dataset": self.root,
            "ok": self.ok,
            "deep": self.deep,
            "seconds": round(self.seconds, 3),
            "total": self.total,
            "listed": len(self.findings),
            "max_errors": self.max_errors,
            "stats": dict(self.stats),
            "checks": [
                {
                    "check": c,
                    "status": self.status(c),
                    "count": self.counts.get(c, 0),
                    "what": CHECKS.get(c, ""),
                }
                for c in names
                if c != "internal" or self.counts.get(c)
            ],
            "findings": [f.to_dict() for f in self.findings],
        }


class _Collector:
    """Findings as checks report them: every one counted, the first ``max_errors`` kept."""

    def __init__(self, max_errors: int) -> None:
        self.max_errors = max(max_errors, 0)
        self.findings: list[Finding] = []
        self.counts: Counter[str] = Counter()
        self.ran: set[str] = set()

    def add(self, check: str, location: str, found: str, expected: str) -> None:
        self.counts[check] += 1
        if len(self.findings) < self.max_errors:
            self.findings.append(Finding(check, location, found, expected))

    def add_rows(
        self,
        check: str,
        rows: Sequence[int] | NDArray[np.intp],
        location: Callable[[int], str],
        found: Callable[[int], str],
        expected: Callable[[int], str],
    ) -> None:
        """Findings of many rows; the found/expected texts are made only for listed ones."""
        self.counts[check] += len(rows)
        room = max(self.max_errors - len(self.findings), 0)
        for r in list(rows[:room]):
            i = int(r)
            self.findings.append(Finding(check, location(i), found(i), expected(i)))

    @contextmanager
    def guard(self, what: str, *checks: str) -> Iterator[None]:
        """Run a group of checks; an exception becomes an ``internal`` finding, not a crash."""
        self.ran.update(checks)
        try:
            yield
        except Exception as exc:  # a broken input must not stop the other checks
            self.add("internal", what, f"{type(exc).__name__}: {exc}", "the check to complete")


@dataclass(frozen=True)
class _City:
    """What the row checks need of one city: its record, grid and georeference."""

    record: dict[str, Any]
    grid: GridSpec
    georef: Georeference


_SAFE_PATH = re.compile(r"^(?!/)(?![A-Za-z]:)(?!.*\\)(?!(.*/)?\.\.(/|$)).+$", re.DOTALL)


def _escape_reason(path: Any) -> str | None:
    """Why a dataset path could escape the root (or is no path), or None for a safe one."""
    if isinstance(path, str) and _SAFE_PATH.match(path):
        return None
    if not isinstance(path, str) or not path:
        return "an empty path"
    if "\\" in path:
        return "a backslash"
    if re.match(r"^[A-Za-z]:", path):
        return "a drive letter"
    try:
        safe_relpath(path)
    except OutputPathError:
        return "an absolute path" if path.startswith("/") else "'..'"
    return None


def _num(df: pd.DataFrame, col: str) -> NDArray[np.float64]:
    """A column as floats (NaN where missing or not a number: the schema checks report those)."""
    if col not in df.columns:
        return np.full(len(df), np.nan)
    return pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float, na_value=np.nan)


def _text(df: pd.DataFrame, col: str) -> NDArray[np.object_]:
    """A column as Python objects (strings; None where missing)."""
    if col not in df.columns:
        return np.full(len(df), None, dtype=object)
    return np.asarray(df[col].astype(object).where(df[col].notna(), None), dtype=object)


def _ext_of(manifest: Mapping[str, Any] | None) -> str:
    """The dataset's image format from its recipe (jpg when unknown)."""
    recipe = manifest.get("recipe") if isinstance(manifest, dict) else None
    output = recipe.get("output") if isinstance(recipe, dict) else None
    fmt = output.get("image_format") if isinstance(output, dict) else None
    return fmt if fmt in ("jpg", "png") else "jpg"


class _Rows:
    """Row checks of one table: its columns as arrays, findings located by table, row and id."""

    def __init__(
        self, col: _Collector, table: str, df: pd.DataFrame, id_column: str | None = None
    ) -> None:
        self.col, self.table, self.df = col, table, df
        self.ids = _text(df, id_column) if id_column and id_column in df.columns else None
        self._nums: dict[str, NDArray[np.float64]] = {}
        self._texts: dict[str, NDArray[np.object_]] = {}

    def num(self, name: str) -> NDArray[np.float64]:
        """A column as floats (cached)."""
        if name not in self._nums:
            self._nums[name] = _num(self.df, name)
        return self._nums[name]

    def text(self, name: str) -> NDArray[np.object_]:
        """A column as objects (cached)."""
        if name not in self._texts:
            self._texts[name] = _text(self.df, name)
        return self._texts[name]

    def where(self, i: int) -> str:
        sid = self.ids[i] if self.ids is not None else None
        return f"{self.table} row {i}" + (f" ({sid})" if isinstance(sid, str) else "")

    def compare(
        self,
        check: str,
        name: str,
        idx: NDArray[np.intp],
        want: Any,
        why: str,
        tol: float | None = None,
        *,
        angle: bool = False,
        got: Any = None,
    ) -> None:
        """Findings at rows ``idx`` where column ``name`` (or ``got``) differs from ``want``.

        With ``tol`` numbers may differ that much (angles around the circle) and a missing
        value is skipped (the schema checks report it); without, values must be equal.
        """
        if got is None:
            got = (self.text(name) if tol is None else self.num(name))[idx]
        want = np.asarray(want, dtype=object if tol is None else float)
        if tol is None:
            bad = np.flatnonzero([g is not None and g != w for g, w in zip(got, want, strict=True)])
        else:
            g, w = np.asarray(got, float), want
            gap = angle_difference(g, w) if angle else np.abs(g - w)
            bad = np.flatnonzero(np.isfinite(g) & np.isfinite(w) & ~(gap <= tol))
        self.col.add_rows(
            check,
            bad,
            lambda k: self.where(int(idx[k])),
            lambda k: f"{name} = {_shown(got[k])}",
            lambda k: f"{_shown(want[k])} ({why})",
        )

    def flag(
        self, check: str, idx: NDArray[np.intp], found: Callable[[int], str], expected: str
    ) -> None:
        """Findings for table rows ``idx``; ``found`` takes the row."""
        self.col.add_rows(check, idx, self.where, found, lambda _i: expected)


def _objects(values: Iterable[Any]) -> NDArray[np.object_]:
    return np.array(list(values), dtype=object)


def _whole_in(x: NDArray[np.float64], n: int) -> NDArray[np.bool_]:
    """Values that are whole numbers in [0, n)."""
    ok = np.isfinite(x)
    return np.asarray(ok & (np.where(ok, x, 0.5) % 1 == 0) & (x >= 0) & (x < n))


# ----------------------------------------------------------------------------- documents


def _load_json(root: Path, rel: str, col: _Collector, check: str) -> Any:
    """A JSON document, or None after a finding when it is unreadable (missing: files.exist)."""
    path = root / rel
    if not path.is_file():
        col.add("files.exist", rel, "no such file", "the file the dataset layout names")
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        col.add(check, rel, f"unreadable or not JSON ({exc})", "a JSON document")
        return None


def _schema_findings(col: _Collector, check: str, rel: str, name: str, doc: Any) -> bool:
    """Schema findings of one document (fast gate; jsonschema words the rejected); True when
    it is valid."""
    why = _fast_reject(name)(doc)
    if why is None:
        return True
    messages = validate_json(name, doc) or [f"{why} (fastjsonschema)"]
    for m in messages:
        col.add(check, rel, m, f"valid against {name}.schema.json")
    return not messages


def _check_cities(root: Path, col: _Collector, refs: dict[str, str]) -> dict[str, _City]:
    """City records and sidecars against their schemas; the usable cities by id."""
    cities: dict[str, _City] = {}
    for rec_path in sorted((root / "cities").glob("*/city.json")):
        rel = rec_path.relative_to(root).as_posix()
        record = _load_json(root, rel, col, "schema.city")
        if record is None or not _schema_findings(col, "schema.city", rel, "city", record):
            continue
        cid = rec_path.parent.name
        if record["city_id"] != cid:
            col.add("ids.city", rel, f"city_id {record['city_id']!r}", f"{cid!r} (its folder)")
            continue
        for key in ("image", "dsm", "sidecar"):
            if isinstance(record.get(key), str):
                refs.setdefault(record[key], f"{rel} {key}")
        sidecar = record["sidecar"]
        if (root / sidecar).is_file():
            side = _load_json(root, sidecar, col, "schema.sidecar")
            if side is not None:
                _schema_findings(col, "schema.sidecar", sidecar, "sidecar", side)
        try:
            g = record["grid"]
            size = (int(record["width"]), int(record["height"]))
            grid = GridSpec(*size, int(g["tile_size"]), int(g["stride_tiles"]), g["sampling_half"])
            georef = Georeference.from_record(record["georeference"])
        except (BearingDataError, ValueError) as exc:
            col.add("schema.city", rel, f"unusable georeference or grid ({exc})", "a valid one")
            continue
        cities[cid] = _City(record, grid, georef)
    return cities


_ID_COLUMN = {"metadata": "sample_id", "tiles": "tile_id", "blocks": "block_id"}


def _check_table(root: Path, col: _Collector, name: str, schema: str) -> pd.DataFrame | None:
    """One CSV table against its row schema: ``columns``, ``schema.{schema}``, ``ids.unique``
    (None when it is missing: the file checks report that)."""
    path = root / name
    if not path.is_file():
        return None
    try:
        df = read_csv_table(schema, path)
    except (OSError, ValueError) as exc:
        col.add(f"schema.{schema}", name, f"unreadable as CSV ({exc})", "a CSV table")
        return None
    rows = _Rows(col, name, df, _ID_COLUMN.get(schema))
    checks = {"columns": "columns", "cells": f"schema.{schema}", "unique": "ids.unique"}
    for issue in table_issues(schema, df):
        if issue.kind == "columns":
            col.add("columns", name, issue.problem, issue.expected)
        else:
            rows.flag(checks[issue.kind], issue.rows, issue.found, issue.expected)
    return df


# ----------------------------------------------------------------------------- rows


def _check_tiles_rows(col: _Collector, tiles: pd.DataFrame, cities: Mapping[str, _City]) -> None:
    """``tiles.grid``: each tiles.csv row against its city's grid and georeference."""
    rows = _Rows(col, layout.TILES_TABLE, tiles, "tile_id")
    city, r, c = rows.text("city_id"), rows.num("row"), rows.num("col")
    for cid, cty in cities.items():
        g, t = cty.grid, cty.grid.tile_size
        idx = np.flatnonzero(city == cid)
        ok = _whole_in(r[idx], g.n_tile_rows) & _whole_in(c[idx], g.n_tile_cols)
        rows.flag(
            "tiles.grid",
            idx[~ok],
            lambda i: f"(row, col) = ({r[i]}, {c[i]})",
            f"inside the {g.n_tile_rows}x{g.n_tile_cols} tile grid",
        )
        idx = idx[ok]
        ri, ci = r[idx].astype(np.int64), c[idx].astype(np.int64)
        names = _objects(TileIndex(int(a), int(b)).name(cid) for a, b in zip(ri, ci, strict=True))
        exts = [_ext(p) for p in rows.text("path")[idx]]
        paths = _objects(layout.tile_path(cid, n, e) for n, e in zip(names, exts, strict=True))
        lon, lat = cty.georef.pixel_to_lonlat(ci * t + t / 2, ri * t + t / 2)
        where = "the tile centre through the georeference"
        for name, want, why, tol in (
            ("tile_id", names, "{city}_r{row:02}_c{col:02}", None),
            ("path", paths, "tiles/{city}/{tile_id}.{ext}", None),
            ("x0", ci * t, f"{t} px tiles", 0.0),
            ("y0", ri * t, f"{t} px tiles", 0.0),
            ("x1", ci * t + t, f"{t} px tiles", 0.0),
            ("y1", ri * t + t, f"{t} px tiles", 0.0),
            ("center_lon", lon, where, _LONLAT_TOL),
            ("center_lat", lat, where, _LONLAT_TOL),
        ):
            rows.compare("tiles.grid", name, idx, want, why, tol)


def _check_blocks_rows(col: _Collector, blocks: pd.DataFrame, cities: Mapping[str, _City]) -> None:
    """``tiles.grid`` and ``tiles.block``: each blocks.csv row against its city's grid."""
    rows = _Rows(col, layout.BLOCKS_TABLE, blocks, "block_id")
    city, bxs, bys = rows.text("city_id"), rows.num("block_x"), rows.num("block_y")
    for cid, cty in cities.items():
        g = cty.grid
        idx = np.flatnonzero(city == cid)
        ok = _whole_in(bxs[idx], g.n_blocks_x) & _whole_in(bys[idx], g.n_blocks_y)
        rows.flag(
            "tiles.block",
            idx[~ok],
            lambda i: f"(block_x, block_y) = ({bxs[i]}, {bys[i]})",
            f"inside the {g.n_blocks_x}x{g.n_blocks_y} block grid",
        )
        idx = idx[ok]
        blks = [BlockIndex(int(a), int(b)) for a, b in zip(bxs[idx], bys[idx], strict=True)]
        centres = np.array([g.block_center(b) for b in blks], dtype=float).reshape(-1, 2)
        slots = np.array([[t.name(cid) for t in g.block_tiles(b)] for b in blks], dtype=object)
        lon, lat = cty.georef.pixel_to_lonlat(centres[:, 0], centres[:, 1])
        where = "the block centre through the georeference"
        for name, want, why, tol in (
            ("block_id", _objects(b.name(cid) for b in blks), "{city}_b{bx:02}_{by:02}", None),
            ("cx", centres[:, 0], "the corner its tiles share", 0.0),
            ("cy", centres[:, 1], "the corner its tiles share", 0.0),
            ("center_lon", lon, where, _LONLAT_TOL),
            ("center_lat", lat, where, _LONLAT_TOL),
        ):
            rows.compare("tiles.grid", name, idx, want, why, tol)
        for k in range(4):
            want = slots[:, k] if len(blks) else slots
            rows.compare("tiles.block", f"p{k + 1}_tile", idx, want, f"tile p{k + 1} of the block")


def _ext(path: Any) -> str:
    return path.rsplit(".", 1)[-1] if isinstance(path, str) and "." in path else "jpg"


def _check_city_ids(
    col: _Collector, name: str, df: pd.DataFrame, cities: Mapping[str, _City]
) -> None:
    """``ids.city``: rows whose city has no usable cities/{id}/city.json."""
    city = _text(df, "city_id")
    unknown = np.flatnonzero([c is not None and c not in cities for c in city])
    known = ", ".join(sorted(cities)) or "none"
    id_column = next((c for c in ("sample_id", "tile_id", "block_id") if c in df.columns), None)
    _Rows(col, name, df, id_column).flag(
        "ids.city",
        unknown,
        lambda i: f"city_id = {city[i]!r}",
        f"a city with a valid city.json ({known})",
    )


def _stem(path: Any) -> str | None:
    """A path's file name without its extension."""
    return path.rsplit("/", 1)[-1].rsplit(".", 1)[0] if isinstance(path, str) else None


def _check_metadata_rows(
    col: _Collector,
    meta: pd.DataFrame,
    cities: Mapping[str, _City],
    tile_paths: Mapping[str, str],
    ext: str,
) -> None:
    """Labels, ids and tile paths of metadata.csv, recomputed per city, vectorised."""
    rows = _Rows(col, layout.METADATA, meta, "sample_id")
    with col.guard("metadata.csv labels", "labels.norm", "labels.vector_norm", "labels.theta"):
        every = np.arange(len(meta))
        c, s = rows.num("x_cosa"), rows.num("y_sina")
        rad = np.deg2rad(rows.num("theta"))
        for check, name, want, why, tol, got in (
            ("labels.norm", "x_uccs", rows.num("x_norm"), "x_norm", _TOL, None),
            ("labels.norm", "y_uccs", -rows.num("y_norm"), "-y_norm", _TOL, None),
            ("labels.vector_norm", "x_cosa^2 + y_sina^2", 1.0 + 0 * c, "1", 1e-6, c * c + s * s),
            ("labels.theta", "x_cosa", np.cos(rad), "cos(theta)", _TOL, None),
            ("labels.theta", "y_sina", np.sin(rad), "sin(theta)", _TOL, None),
        ):
            rows.compare(check, name, every, want, why, tol, got=got)
        theta = heading_to_theta(rows.num("heading_deg"))
        rows.compare(
            "labels.theta", "theta", every, theta, "(360 - heading_deg) % 360", _TOL, angle=True
        )
    city = rows.text("city_id")
    for cid, cty in cities.items():
        checks = ("labels.recomputed", "labels.lonlat", "labels.norm", "tiles.block", "ids.sample")
        with col.guard(f"metadata.csv rows of {cid}", *checks):
            _check_city_rows(rows, cid, cty, np.flatnonzero(city == cid), tile_paths, ext)
    with col.guard("metadata.csv cities", "ids.city"):
        _check_city_ids(col, layout.METADATA, meta, cities)


def _flag_outside(rows: _Rows, idx: NDArray[np.intp], name: str, lim: float) -> None:
    """``labels.norm``: rows whose offset lies outside the block's sampling area."""
    got = rows.num(name)
    out = idx[np.isfinite(got[idx]) & (np.abs(got[idx]) > lim + _TOL)]
    rows.flag(
        "labels.norm",
        out,
        lambda i: f"{name} = {got[i]!r}",
        f"within +-{lim} (the block's sampling area)",
    )


def _check_city_rows(
    rows: _Rows,
    cid: str,
    cty: _City,
    idx: NDArray[np.intp],
    tile_paths: Mapping[str, str],
    ext: str,
) -> None:
    """The checks of one city's metadata rows that need its grid or georeference."""
    g = cty.grid
    bxf, byf = rows.num("block_x"), rows.num("block_y")
    ok = _whole_in(bxf[idx], g.n_blocks_x) & _whole_in(byf[idx], g.n_blocks_y)
    rows.flag(
        "tiles.block",
        idx[~ok],
        lambda i: f"(block_x, block_y) = ({bxf[i]}, {byf[i]})",
        f"inside the {g.n_blocks_x}x{g.n_blocks_y} block grid",
    )
    idx = idx[ok]
    bx, by = bxf[idx].astype(np.int64), byf[idx].astype(np.int64)
    t, stride, unit = g.tile_size, g.stride_tiles, g.norm_unit
    u, v = rows.num("u")[idx], rows.num("v")[idx]
    x_norm = (u - t * (bx * stride + 1.0)) / unit
    y_norm = (v - t * (by * stride + 1.0)) / unit
    lon, lat = cty.georef.pixel_to_lonlat(u, v)
    finite = np.isfinite(u) & np.isfinite(v)
    up = np.full(len(idx), np.nan)
    up[finite] = cty.georef.up_azimuth(u[finite], v[finite])
    true_heading = wrap_degrees(rows.num("heading_deg")[idx] + up)
    where = f"pixel (u, v) through the {cid} georeference"
    for check, name, want, why, tol in (
        ("labels.recomputed", "x_norm", x_norm, "(u - cx) / norm_unit_px", _TOL),
        ("labels.recomputed", "y_norm", y_norm, "(v - cy) / norm_unit_px", _TOL),
        ("labels.lonlat", "lon", lon, where, _LONLAT_TOL),
        ("labels.lonlat", "lat", lat, where, _LONLAT_TOL),
    ):
        rows.compare(check, name, idx, want, why, tol)
    rows.compare(
        "labels.recomputed",
        "true_heading_deg",
        idx,
        true_heading,
        "heading_deg + meridian convergence",
        _HEADING_TOL,
        angle=True,
    )
    lim = g.half / unit
    for name in ("x_norm", "y_norm"):
        _flag_outside(rows, idx, name, lim)
    # ids and file names
    si = rows.num("sample_index")[idx]
    has = np.isfinite(si)
    keys = zip(bx[has], by[has], si[has].astype(np.int64), strict=True)
    want_ids = _objects(f"{cid}_b{a:02d}_{b:02d}_s{i:03d}" for a, b, i in keys)
    rows.compare(
        "ids.sample",
        "sample_id",
        idx[has],
        want_ids,
        "{city}_b{block_x:02}_{block_y:02}_s{sample_index:03}",
    )
    ids = rows.text("sample_id")[idx]
    for name in ("json_path", "sat_path"):
        stems = _objects(_stem(p) for p in rows.text(name)[idx])
        rows.compare(
            "ids.sample", f"{name} file name", idx, ids, "named after sample_id", got=stems
        )
    # the block's four tiles, slot by slot (one lookup per block)
    codes, first, inv = np.unique(
        bx * (g.n_blocks_y + 1) + by, return_index=True, return_inverse=True
    )
    for k in range(4):
        names = [g.block_tiles(BlockIndex(int(bx[f]), int(by[f])))[k].name(cid) for f in first]
        paths = _objects(tile_paths.get(n, layout.tile_path(cid, n, ext)) for n in names)
        name = f"p{k + 1}_path"
        rows.compare(
            "tiles.block",
            name,
            idx,
            paths[inv] if len(codes) else paths,
            f"tile p{k + 1} of the block",
        )


# ----------------------------------------------------------------------------- files

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"
_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_IMAGE_EXT = frozenset({"jpg", "jpeg", "png", "tif", "tiff"})

#: Fields of a per-sample JSON and the metadata.csv column each must equal.
_MATCH: tuple[tuple[str, str, Callable[[dict[str, Any]], Any]], ...] = (
    ("sample_id", "sample_id", lambda d: d["sample_id"]),
    ("city_id", "city_id", lambda d: d["city_id"]),
    ("block_x", "block_x", lambda d: d["block_x"]),
    ("block_y", "block_y", lambda d: d["block_y"]),
    ("sample_index", "sample_index", lambda d: d["sample_index"]),
    ("center_px[0]", "u", lambda d: d["center_px"][0]),
    ("center_px[1]", "v", lambda d: d["center_px"][1]),
    ("center_lonlat[0]", "lon", lambda d: d["center_lonlat"][0]),
    ("center_lonlat[1]", "lat", lambda d: d["center_lonlat"][1]),
    ("heading_deg", "heading_deg", lambda d: d["heading_deg"]),
    ("true_heading_deg", "true_heading_deg", lambda d: d["true_heading_deg"]),
    ("theta_deg", "theta", lambda d: d["theta_deg"]),
    *(
        (f"labels.{k}", k, lambda d, k=k: d["labels"][k])
        for k in ("x_norm", "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina")
    ),
    *((f"tiles.p{k}", f"p{k}_path", lambda d, k=k: d["tiles"][f"p{k}"]) for k in range(1, 5)),
    ("image_path", "sat_path", lambda d: d["image_path"]),
    *((f"iou.p{k}", f"iou_p{k}", lambda d, k=k: d["iou"][f"p{k}"]) for k in range(1, 5)),
    ("outside_fraction", "outside_fraction", lambda d: d["outside_fraction"]),
    ("nodata_fraction", "nodata_fraction", lambda d: d["nodata_fraction"]),
    ("meters_per_pixel", "gsd_m", lambda d: d["meters_per_pixel"]),
    ("patch_size_px", "patch_size", lambda d: d["patch_size_px"]),
    ("uav.image_path", "uav_path", lambda d: (d.get("uav") or {}).get("image_path")),
    ("weather.image_path", "weather_path", lambda d: (d.get("weather") or {}).get("image_path")),
)

_Raw = tuple[str, str, str, str]  # check, location, found, expected


@dataclass(frozen=True)
class _FilePlan:
    """One file to read: its manifest entry (size, sha256), the image size it must decode to,
    and, for a per-sample JSON, the metadata.csv row that refers to it."""

    rel: str
    entry: tuple[int, str] | None = None
    shape: tuple[int, int] | None = None
    sample_row: int | None = None


@dataclass
class _FileResult:
    """What reading one file found; ``values`` are a valid sample JSON's :data:`_MATCH` fields."""

    size: int = 0
    raws: list[_Raw] = field(default_factory=list)
    values: tuple[Any, ...] | None = None


def _format_problem(ext: str, data: bytes) -> tuple[str, str] | None:
    """(found, expected) when an image's header or trailer bytes are wrong, else None."""
    if ext in ("jpg", "jpeg"):
        if data[:3] != b"\xff\xd8\xff" or data[-2:] != b"\xff\xd9":
            got = f"starts {data[:3].hex(' ') or '(empty)'}, ends {data[-2:].hex(' ')}"
            return got, "JPEG: starts ff d8 ff (SOI), ends ff d9 (EOI)"
    elif ext == "png":
        if data[:8] != _PNG_SIGNATURE or data[-12:] != _PNG_IEND:
            return f"starts {data[:8].hex(' ')}, ends {data[-12:].hex(' ')}", "PNG signature, IEND"
    elif ext in ("tif", "tiff") and data[:4] not in _TIFF_MAGIC:
        return f"starts {data[:4].hex(' ')}", "a TIFF header (II*\\0 or MM\\0*)"
    return None


def _decoded_shape(ext: str, data: bytes) -> tuple[int, int] | None:
    """(height, width) of a decoded image, or None when it does not decode."""
    if ext not in ("tif", "tiff"):
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        return None if image is None else (int(image.shape[0]), int(image.shape[1]))
    import warnings

    from rasterio.errors import NotGeoreferencedWarning, RasterioError
    from rasterio.io import MemoryFile

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with MemoryFile(data) as mem, mem.open() as ds:
                arr = ds.read()
    except (RasterioError, ValueError):
        return None
    return int(arr.shape[1]), int(arr.shape[2])


def _inspect(root: Path, plan: _FilePlan, deep: bool) -> _FileResult:
    """Read one file once: size, sha256, image header/trailer (decode with ``deep``), and for a
    per-sample JSON its schema and consistency, keeping the fields to match with its row."""
    rel = plan.rel
    try:
        data = (root / rel).read_bytes()
    except OSError as exc:
        why = f"unreadable ({exc.strerror or exc})"
        return _FileResult(raws=[("files.exist", rel, why, "a readable file")])
    res = _FileResult(size=len(data))
    if plan.entry is not None:
        size, sha = plan.entry
        if len(data) != size:
            res.raws.append(("files.size", rel, f"{len(data)} bytes", f"{size} bytes (manifest)"))
        digest = hashlib.sha256(data).hexdigest()
        if digest != sha:
            res.raws.append(("manifest.checksum", rel, f"sha256 {digest}", f"{sha} (manifest)"))
    ext = rel.rsplit(".", 1)[-1].lower()
    if ext in _IMAGE_EXT:
        if (problem := _format_problem(ext, data)) is not None:
            res.raws.append(("files.format", rel, *problem))
        if deep and (shape := _decoded_shape(ext, data)) != plan.shape:
            want = f"{plan.shape[1]}x{plan.shape[0]} px" if plan.shape else f"a {ext} image"
            got = "does not decode" if shape is None else f"decodes to {shape[1]}x{shape[0]} px"
            if shape is None or plan.shape is not None:
                res.raws.append(("files.decode", rel, got, want))
    if plan.sample_row is not None:
        try:
            doc, finite = _loads(data)
        except ValueError as exc:
            res.raws.append(("schema.sample", rel, f"not valid JSON ({exc})", "a JSON document"))
            return res
        issues = _sample_issues(rel, doc, finite=finite)
        res.raws += [(i.check, rel, i.found, i.expected) for i in issues]
        if not any(i.check == "schema.sample" for i in issues):
            res.values = tuple(get(doc) for _, _, get in _MATCH)
    return res


def _check_sample_match(
    col: _Collector, meta: pd.DataFrame, found: Sequence[tuple[int, str, tuple[Any, ...]]]
) -> None:
    """``samples.match``: the fields of every valid per-sample JSON against its metadata row."""
    if not found:
        return
    rows = np.array([r for r, _, _ in found], dtype=np.intp)
    rels = [rel for _, rel, _ in found]
    for k, (label, column, _) in enumerate(_MATCH):
        if column in meta.columns:
            got = [values[k] for _, _, values in found]
            _match_column(col, meta, rows, rels, label, column, got)


def _match_column(
    col: _Collector,
    meta: pd.DataFrame,
    rows: NDArray[np.intp],
    rels: Sequence[str],
    label: str,
    column: str,
    got: Sequence[Any],
) -> None:
    """One JSON field of every sample against its metadata column (numbers within 1e-9)."""
    want: NDArray[Any]
    if column in ("sample_id", "city_id") or column.endswith("_path"):
        want = _text(meta, column)[rows]
        bad = np.flatnonzero([w is not None and g != w for g, w in zip(got, want, strict=True)])
    else:
        want = _num(meta, column)[rows]
        gap = np.abs(np.asarray(got, dtype=float) - want)
        bad = np.flatnonzero(np.isfinite(want) & ~(gap <= _TOL * np.maximum(1.0, np.abs(want))))
    col.add_rows(
        "samples.match",
        bad,
        lambda i: rels[i],
        lambda i: f"{label} = {got[i]!r}",
        lambda i: f"{_shown(want[i])} (metadata.csv row {rows[i]}, {column})",
    )


def _walk(root: Path) -> tuple[set[str], list[str]]:
    """Every file under ``root`` (POSIX relative paths; staging folders skipped), and the
    symbolic links that point outside it."""
    files: set[str] = set()
    escaping: list[str] = []
    top = root.resolve()
    stack: list[tuple[str, str]] = [("", str(root))]
    while stack:
        prefix, folder = stack.pop()
        with os.scandir(folder) as entries:
            for entry in entries:
                rel = prefix + entry.name
                if entry.is_symlink() and not Path(entry.path).resolve().is_relative_to(top):
                    escaping.append(rel)
                elif entry.is_dir(follow_symlinks=False):
                    if not (prefix == "" and entry.name.startswith(STAGING_PREFIX)):
                        stack.append((rel + "/", entry.path))
                else:
                    files.add(rel)
    return files, escaping


def _sample_rows(meta: pd.DataFrame | None) -> dict[str, int]:
    """Per-sample JSON path -> the first metadata.csv row that names it."""
    if meta is None or "json_path" not in meta.columns:
        return {}
    out: dict[str, int] = {}
    for i, rel in enumerate(_text(meta, "json_path")):
        if isinstance(rel, str):
            out.setdefault(rel, i)
    return out


def _image_shapes(
    meta: pd.DataFrame | None, tiles: pd.DataFrame | None, cities: Mapping[str, _City]
) -> dict[str, tuple[int, int]]:
    """(height, width) each image must decode to, where a table or record says."""
    shapes: dict[str, tuple[int, int]] = {}
    for cty in cities.values():
        hw = (int(cty.record["height"]), int(cty.record["width"]))
        for key in ("image", "dsm"):
            if isinstance(cty.record.get(key), str):
                shapes[cty.record[key]] = hw
    if tiles is not None:
        h = _num(tiles, "y1") - _num(tiles, "y0")
        w = _num(tiles, "x1") - _num(tiles, "x0")
        for p, hh, ww in zip(_text(tiles, "path"), h, w, strict=False):
            if isinstance(p, str) and np.isfinite(hh) and np.isfinite(ww):
                shapes[p] = (int(hh), int(ww))
    if meta is not None:
        for p, s in zip(_text(meta, "sat_path"), _num(meta, "patch_size"), strict=False):
            if isinstance(p, str) and np.isfinite(s):
                shapes[p] = (int(s), int(s))
    return shapes


def _table_refs(refs: dict[str, str], name: str, df: pd.DataFrame, columns: Iterable[str]) -> None:
    """Paths a table refers to, each with the first row that does."""
    rows = _Rows(_Collector(0), name, df, "sample_id")
    for column in columns:
        if column not in df.columns:
            continue
        values = _text(df, column)
        for i in np.flatnonzero(~df[column].duplicated().to_numpy()):
            p = values[i]
            if isinstance(p, str) and p:
                refs.setdefault(p, f"{rows.where(int(i))}, {column}")


def _listed(col: _Collector, manifest: Any) -> dict[str, tuple[int, str]] | None:
    """manifest.json's files (size, sha256) by path; escaping paths become findings."""
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, dict):
        return None
    listed: dict[str, tuple[int, str]] = {}
    for rel, entry in files.items():
        if (why := _escape_reason(rel)) is not None:
            col.add("paths.escape", "manifest.json files", f"{rel!r}: {why}", "a relative path")
        elif isinstance(entry, dict):
            listed[rel] = (entry.get("size", -1), str(entry.get("sha256", "")))
    return listed


@dataclass(frozen=True)
class _ChunkTask:
    """A work unit of the files pass: some files of one dataset."""

    root: Path
    plans: tuple[_FilePlan, ...]
    deep: bool


def _inspect_chunk(task: _ChunkTask) -> list[_FileResult]:
    return [_inspect(task.root, p, task.deep) for p in task.plans]


@dataclass(frozen=True)
class _FilesPass:
    """What :func:`_check_files` counted, and the valid sample JSONs' fields by metadata row."""

    stats: dict[str, int]
    samples: list[tuple[int, str, tuple[Any, ...]]]


def _check_files(
    root: Path,
    col: _Collector,
    listed: dict[str, tuple[int, str]] | None,
    refs: dict[str, str],
    sample_rows: Mapping[str, int],
    shapes: Mapping[str, tuple[int, int]],
    deep: bool,
    threads: int,
    progress: ProgressSink,
    scheduler: Scheduler | None = None,
) -> _FilesPass:
    """Paths, existence and manifest listing, then one threaded read of every listed or
    referenced file (hashlib, file reads and image decoding release the GIL)."""
    for rel, where in list(refs.items()):
        if (why := _escape_reason(rel)) is not None:
            col.add("paths.escape", where, f"{rel!r}: {why}", "a path inside the dataset root")
            del refs[rel]
    on_disk, links = _walk(root)
    for rel in links:
        col.add("paths.escape", rel, "a symbolic link out of the dataset", "a file inside it")
    wanted = set(listed or ()) | set(refs)
    for rel in sorted(wanted - on_disk):
        if rel in refs:
            col.add("files.exist", refs[rel], f"{rel}: no such file", "the file it names")
        else:
            col.add("files.exist", rel, "no such file", "the file manifest.json lists")
    if listed is not None:
        for rel in sorted(on_disk - set(listed) - {layout.MANIFEST}):
            col.add("manifest.listed", rel, "not in manifest.json", "listed with size and sha256")
    plans = [
        _FilePlan(rel, (listed or {}).get(rel), shapes.get(rel), sample_rows.get(rel))
        for rel in sorted(wanted & on_disk)
    ]
    progress.start("checking files", len(plans))
    chunks = [plans[i : i + 256] for i in range(0, len(plans), 256)]
    n_bytes = 0
    samples: list[tuple[int, str, tuple[Any, ...]]] = []

    def work(chunk: list[_FilePlan]) -> list[_FileResult]:
        return [_inspect(root, p, deep) for p in chunk]

    def take(chunk: list[_FilePlan], results: list[_FileResult]) -> None:
        nonlocal n_bytes
        for plan, res in zip(chunk, results, strict=True):
            n_bytes += res.size
            for raw in res.raws:
                col.add(*raw)
            if res.values is not None and plan.sample_row is not None:
                samples.append((plan.sample_row, plan.rel, res.values))
        progress.advance(len(chunk))

    if scheduler is not None and scheduler.n_workers > 1:
        # Decoding is CPU-bound: chunks of files as work units on worker processes.
        tasks = [_ChunkTask(root, tuple(c), deep) for c in chunks]
        with executor(scheduler) as ex:
            ex.map(_inspect_chunk, tasks, lambda i, res: take(chunks[i], res))
    else:
        with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="validate") as pool:
            for chunk, results in zip(chunks, pool.map(work, chunks), strict=True):
                take(chunk, results)
    stats = {"files": len(plans), "bytes": n_bytes, "sample_jsons": len(sample_rows)}
    return _FilesPass(stats, samples)


# ----------------------------------------------------------------------------- manifest, splits


def _check_counts(
    col: _Collector,
    manifest: Any,
    tables: Mapping[str, pd.DataFrame | None],
    cities: Mapping[str, _City],
) -> None:
    """``manifest.counts``: table row counts and per-city sizes and counts."""
    if not isinstance(manifest, dict):
        return
    raw_counts, raw_cities = manifest.get("counts"), manifest.get("cities")
    counts: dict[str, Any] = raw_counts if isinstance(raw_counts, dict) else {}
    for key, name in (
        ("tiles", layout.TILES_TABLE),
        ("blocks", layout.BLOCKS_TABLE),
        ("metadata", layout.METADATA),
    ):
        df = tables.get(name)
        if df is not None and counts.get(key) != len(df):
            col.add(
                "manifest.counts",
                f"manifest.json counts.{key}",
                repr(counts.get(key)),
                f"{len(df)} (rows of {name})",
            )
    per_city: dict[str, Any] = raw_cities if isinstance(raw_cities, dict) else {}
    groups = {
        key: df["city_id"].astype(str).value_counts().to_dict()
        for key, df in (
            ("tiles", tables.get(layout.TILES_TABLE)),
            ("blocks", tables.get(layout.BLOCKS_TABLE)),
            ("samples", tables.get(layout.METADATA)),
        )
        if df is not None and "city_id" in df.columns
    }
    for cid, cty in cities.items():
        entry = per_city.get(cid)
        if not isinstance(entry, dict):
            col.add(
                "manifest.counts",
                "manifest.json cities",
                f"no entry for {cid!r}",
                "sizes and counts of every city in cities/",
            )
            continue
        for key in ("width", "height"):
            if entry.get(key) != cty.record[key]:
                col.add(
                    "manifest.counts",
                    f"manifest.json cities.{cid}.{key}",
                    repr(entry.get(key)),
                    f"{cty.record[key]} (cities/{cid}/city.json)",
                )
        for key, by_city in groups.items():
            if key in entry and entry[key] != by_city.get(cid, 0):
                col.add(
                    "manifest.counts",
                    f"manifest.json cities.{cid}.{key}",
                    repr(entry[key]),
                    f"{by_city.get(cid, 0)} (rows of {cid})",
                )
    for cid in sorted(set(per_city) - set(cities)):
        col.add(
            "manifest.counts",
            f"manifest.json cities.{cid}",
            "an entry",
            f"cities/{cid}/city.json, or no entry",
        )


def _split_files(root: Path) -> dict[str, Path]:
    folder = root / _SPLITS_DIR
    return {n: folder / f"{n}.csv" for n in _SPLIT_NAMES if (folder / f"{n}.csv").is_file()}


def _split_ids(col: _Collector, rel: str, path: Path) -> list[str] | None:
    """The sample ids of one split file (``ids.unique`` for repeats), or None without any."""
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    if "sample_id" not in df.columns:
        col.add("columns", rel, f"columns {', '.join(map(str, df.columns))}", "a sample_id column")
        return None
    sids: list[str] = df["sample_id"].tolist()
    dup = np.flatnonzero(df["sample_id"].duplicated().to_numpy())
    col.add_rows(
        "ids.unique",
        dup,
        lambda i: f"{rel} row {i}",
        lambda i: f"sample_id = {sids[i]!r} again",
        lambda _i: "each id once",
    )
    return sids


def _check_splits(col: _Collector, files: Mapping[str, Path], meta: pd.DataFrame | None) -> None:
    """splits/{train,val,test}.csv: disjoint, all non-excluded samples, as the split column says."""
    ids = _text(meta, "sample_id") if meta is not None else np.array([], dtype=object)
    known = set(ids.tolist())
    split = _text(meta, "split") if meta is not None and "split" in meta.columns else None
    column = dict(zip(ids, split, strict=True)) if split is not None else {}
    member: dict[str, list[str]] = {}
    for name, path in files.items():
        rel = f"{_SPLITS_DIR}/{name}.csv"
        for i, sid in enumerate(_split_ids(col, rel, path) or []):
            if sid not in known:
                col.add("splits.complete", f"{rel} row {i}", repr(sid), "a metadata.csv sample")
            elif split is not None and column[sid] != name:
                col.add(
                    "splits.consistent",
                    f"{rel} row {i}",
                    f"{sid} in {name}",
                    f"split column: {column[sid]}",
                )
            names = member.setdefault(sid, [])
            if name not in names:
                names.append(name)
    for sid, names in member.items():
        if len(names) > 1:
            where = ", ".join(f"{_SPLITS_DIR}/{n}.csv" for n in names)
            col.add("splits.disjoint", where, f"{sid} in {' and '.join(names)}", "one split")
    for i, sid in enumerate(ids):
        want = column.get(sid)
        if sid not in member and want != "excluded":
            expected = f"in {_SPLITS_DIR}/{want}.csv" if want else "in train, val or test"
            col.add("splits.complete", f"metadata.csv row {i} ({sid})", "in no split", expected)


# ----------------------------------------------------------------------------- the whole check


class _NoProgress:
    def start(self, description: str, total: int) -> None:
        """Nothing to draw."""

    def advance(self, n: int = 1) -> None:
        """Nothing to draw."""


def check_dataset(
    root: Path,
    *,
    deep: bool = False,
    max_errors: int = 20,
    threads: int | None = None,
    progress: ProgressSink | None = None,
    scheduler: Scheduler | None = None,
) -> ValidationReport:
    """Run every check of :data:`CHECKS` over a dataset (``files.decode`` only with ``deep``).

    Findings are listed up to ``max_errors`` and counted all. Every file the manifest lists or
    a table references is read once, on ``threads`` threads (default: up to 4), for its size,
    sha256 and header bytes; ``deep`` also decodes every image. With a ``scheduler`` of more
    than one worker the reads run on worker processes instead (decoding is CPU-bound).
    """
    if not root.is_dir():
        raise DatasetError(
            f"dataset folder '{root}' does not exist",
            "give the folder made by 'bearing-data build'",
        )
    t0 = time.perf_counter()
    col = _Collector(max_errors)
    sink: ProgressSink = progress or _NoProgress()
    threads = threads or min(4, os.cpu_count() or 1)
    refs: dict[str, str] = {
        layout.TILES_TABLE: "the dataset layout",
        layout.BLOCKS_TABLE: "the dataset layout",
    }
    manifest: Any = None
    with col.guard(layout.MANIFEST, "schema.manifest"):
        manifest = _load_json(root, layout.MANIFEST, col, "schema.manifest")
        if manifest is not None:
            _schema_findings(col, "schema.manifest", layout.MANIFEST, "manifest", manifest)
    cities: dict[str, _City] = {}
    with col.guard("cities", "schema.city", "schema.sidecar", "ids.city"):
        cities = _check_cities(root, col, refs)
    tables: dict[str, pd.DataFrame | None] = {}
    for name, schema in (
        (layout.TILES_TABLE, "tiles"),
        (layout.BLOCKS_TABLE, "blocks"),
        (layout.METADATA, "metadata"),
    ):
        tables[name] = None
        with col.guard(name, "columns", f"schema.{schema}", "ids.unique"):
            tables[name] = _check_table(root, col, name, schema)
    tiles, blocks, meta = (
        tables[n] for n in (layout.TILES_TABLE, layout.BLOCKS_TABLE, layout.METADATA)
    )
    if meta is not None:
        refs[layout.METADATA] = "the dataset layout"
    variants: dict[
        str, pd.DataFrame
    ] = {}  # weather/{condition}/metadata.csv (bearing-data augment)
    for path in sorted(root.glob(_VARIANT_TABLES)):
        rel = path.relative_to(root).as_posix()
        with col.guard(rel, "columns", "schema.metadata", "ids.unique"):
            if (df := _check_table(root, col, rel, "metadata")) is not None:
                variants[rel] = df
    with col.guard("tiles.csv and blocks.csv", "tiles.grid", "tiles.block", "ids.city"):
        for name, df, check_rows in (
            (layout.TILES_TABLE, tiles, _check_tiles_rows),
            (layout.BLOCKS_TABLE, blocks, _check_blocks_rows),
        ):
            if df is not None:
                check_rows(col, df, cities)
                _check_city_ids(col, name, df, cities)
    if meta is not None:
        tile_paths = (
            dict(zip(_text(tiles, "tile_id"), _text(tiles, "path"), strict=False))
            if tiles is not None
            else {}
        )
        _check_metadata_rows(col, meta, cities, tile_paths, _ext_of(manifest))
    stats: dict[str, int] = {"samples": 0 if meta is None else len(meta), "cities": len(cities)}
    checks = [
        "paths.escape",
        "files.exist",
        "files.size",
        "files.format",
        "manifest.checksum",
        "manifest.listed",
        "schema.sample",
        *(["files.decode"] if deep else []),
    ]
    with col.guard("files", *checks):
        listed = _listed(col, manifest)
        if tiles is not None:
            _table_refs(refs, layout.TILES_TABLE, tiles, ["path"])
        if meta is not None:
            _table_refs(refs, layout.METADATA, meta, _PATH_COLUMNS)
        for rel, df in variants.items():
            _table_refs(refs, rel, df, _PATH_COLUMNS)
        shapes = _image_shapes(meta, tiles, cities) if deep else {}
        done = _check_files(
            root, col, listed, refs, _sample_rows(meta), shapes, deep, threads, sink, scheduler
        )
        stats |= done.stats
        if meta is not None:
            with col.guard("samples.match", "samples.match"):
                _check_sample_match(col, meta, done.samples)
    with col.guard("manifest counts", "manifest.counts"):
        _check_counts(col, manifest, tables, cities)
    split_files = _split_files(root)
    if split_files:
        with col.guard("splits", *_SPLIT_CHECKS):
            _check_splits(col, split_files, meta)
    return ValidationReport(
        root=str(root),
        findings=tuple(col.findings),
        counts={k: n for k, n in col.counts.items() if n},
        checks=tuple(c for c in CHECKS if c in col.ran),
        seconds=time.perf_counter() - t0,
        deep=deep,
        max_errors=max_errors,
        stats=stats,
    )
