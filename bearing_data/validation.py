"""Validation of a dataset's JSON documents and CSV tables against the shipped schemas.

* :func:`validate_json` checks one document with ``jsonschema`` (plus: no NaN/Infinity, and
  top-level properties marked ``x-schema`` are checked against that schema too).
* :func:`validate_table` checks a table against a *row* schema: the column order from its
  ``x-columns``, then every column with vectorised pandas operations translated from the
  column's ``type``/``minimum``/``maximum``/``exclusive*``/``enum``/``const``/``pattern``/
  ``minLength``/``maxLength``, and ``x-unique``. A column using other keywords falls back to
  ``jsonschema`` over its distinct values.
* :func:`validate_sample_jsons` checks many per-sample JSON files: a checker compiled once from
  the schema answers valid/invalid fast; only invalid files go through ``jsonschema`` for the
  messages. Name and label consistency (file name vs ``sample_id``, ``x_uccs = x_norm`` ...)
  is checked as well.

Every function returns one-line messages; an empty list means valid.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from jsonschema import Draft202012Validator

from bearing_data import layout
from bearing_data.schemas import describe_error, load_schema, validator

__all__ = [
    "validate_csv",
    "validate_dataset",
    "validate_json",
    "validate_sample_jsons",
    "validate_table",
]

ProgressFn = Callable[[int], None]
Check = Callable[[Any], bool]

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


def validate_json(schema_name: str, obj: Any) -> list[str]:
    """One-line errors of ``obj`` against ``schemas/{schema_name}.schema.json``."""
    errors = [describe_error(e) for e in validator(schema_name).iter_errors(obj)]
    errors.extend(_non_finite(obj))
    props = load_schema(schema_name).get("properties", {})
    if isinstance(obj, dict):
        for key, sub in props.items():
            inner = sub.get("x-schema") if isinstance(sub, dict) else None
            if inner and isinstance(obj.get(key), dict):
                for err in validator(inner).iter_errors(obj[key]):
                    err.path.appendleft(key)
                    errors.append(describe_error(err))
    return errors


# ----------------------------------------------------------------------------- fast checker


class _Unsupported(Exception):
    """The schema uses a keyword the fast checker does not implement."""


_ANNOTATIONS = frozenset(
    {"$schema", "$id", "$comment", "$defs", "definitions", "title", "description", "default",
     "examples", "deprecated", "readOnly", "writeOnly", "format"}
)  # fmt: skip


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


_TYPES: dict[str, Check] = {
    "object": lambda x: isinstance(x, dict),
    "array": lambda x: isinstance(x, list),
    "string": lambda x: isinstance(x, str),
    "boolean": lambda x: isinstance(x, bool),
    "null": lambda x: x is None,
    "number": lambda x: _is_number(x) and math.isfinite(x),
    "integer": lambda x: (isinstance(x, int) and not isinstance(x, bool))
    or (isinstance(x, float) and x.is_integer()),
}


def _always(x: Any) -> bool:
    return True


_OBJECT_MEMBERS = frozenset({"properties", "patternProperties", "additionalProperties"})
_ARRAY_ITEMS = frozenset({"prefixItems", "items"})
_GROUPED = _OBJECT_MEMBERS | _ARRAY_ITEMS | {"if", "then", "else"}
_NUMERIC_OPS: dict[str, Callable[[Any, float], bool]] = {
    "minimum": lambda x, b: bool(x >= b),
    "maximum": lambda x, b: bool(x <= b),
    "exclusiveMinimum": lambda x, b: bool(x > b),
    "exclusiveMaximum": lambda x, b: bool(x < b),
}


def _json_equal(a: Any, b: Any) -> bool:
    """JSON equality: 1 == 1.0, but booleans are not numbers."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a is b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_json_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_json_equal(a[k], b[k]) for k in a)
    if _is_number(a) and _is_number(b):
        return bool(a == b)
    return type(a) is type(b) and bool(a == b)


def _pointer(root: Mapping[str, Any], ref: str) -> Any:
    if not ref.startswith("#"):
        raise _Unsupported(f"non-local $ref {ref}")
    node: Any = root
    for part in ref[1:].split("/")[1:]:
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


class _Compiler:
    """Turns a schema (subset of draft 2020-12) into a predicate; unknown keywords raise."""

    def __init__(self, root: Mapping[str, Any]) -> None:
        self.root = root
        self.refs: dict[str, Check] = {}

    def ref(self, ref: str) -> Check:
        if ref not in self.refs:
            cell: list[Check] = []
            self.refs[ref] = lambda x: cell[0](x)
            cell.append(self.compile(_pointer(self.root, ref)))
        return self.refs[ref]

    def compile(self, schema: Any) -> Check:
        if schema is True:
            return _always
        if schema is False:
            return lambda x: False
        if not isinstance(schema, dict):
            raise _Unsupported(f"schema {schema!r}")
        checks: list[Check] = []
        keys = [k for k in schema if k not in _ANNOTATIONS and not k.startswith("x-")]
        if _OBJECT_MEMBERS & set(keys):
            checks.append(self._object_members(schema))
        if _ARRAY_ITEMS & set(keys):
            checks.append(self._array_items(schema))
        if "if" in keys:
            cond = self.compile(schema["if"])
            then = self.compile(schema.get("then", True))
            other = self.compile(schema.get("else", True))
            checks.append(lambda x: then(x) if cond(x) else other(x))
        for key in keys:
            if key not in _GROUPED:
                checks.append(self._keyword(key, schema[key]))
        if len(checks) == 1:
            return checks[0]

        def all_of(x: Any) -> bool:
            for c in checks:
                if not c(x):
                    return False
            return True

        return all_of

    def _keyword(self, key: str, val: Any) -> Check:  # noqa: C901 - one branch per keyword
        if key == "type":
            names = [val] if isinstance(val, str) else list(val)
            fns = [_TYPES[n] for n in names]
            return fns[0] if len(fns) == 1 else (lambda x: any(f(x) for f in fns))
        if key == "$ref":
            return self.ref(val)
        if key in _NUMERIC_OPS:
            bound = float(val)
            op = _NUMERIC_OPS[key]
            return lambda x: not _is_number(x) or op(x, bound)
        if key == "enum":
            options = list(val)
            if all(isinstance(o, str) for o in options):
                strings = frozenset(options)
                return lambda x: isinstance(x, str) and x in strings
            return lambda x: any(_json_equal(x, o) for o in options)
        if key == "const":
            return lambda x: _json_equal(x, val)
        if key == "pattern":
            rx = re.compile(val)
            return lambda x: not isinstance(x, str) or rx.search(x) is not None
        if key == "minLength":
            return lambda x: not isinstance(x, str) or len(x) >= val
        if key == "maxLength":
            return lambda x: not isinstance(x, str) or len(x) <= val
        if key in ("allOf", "anyOf", "oneOf"):
            subs = [self.compile(s) for s in val]
            if key == "allOf":
                return lambda x: all(s(x) for s in subs)
            if key == "anyOf":
                return lambda x: any(s(x) for s in subs)
            return lambda x: sum(1 for s in subs if s(x)) == 1
        if key == "not":
            sub = self.compile(val)
            return lambda x: not sub(x)
        if key == "required":
            names = list(val)
            return lambda x: not isinstance(x, dict) or all(n in x for n in names)
        if key == "propertyNames":
            sub = self.compile(val)
            return lambda x: not isinstance(x, dict) or all(sub(k) for k in x)
        if key == "minProperties":
            return lambda x: not isinstance(x, dict) or len(x) >= val
        if key == "maxProperties":
            return lambda x: not isinstance(x, dict) or len(x) <= val
        if key == "minItems":
            return lambda x: not isinstance(x, list) or len(x) >= val
        if key == "maxItems":
            return lambda x: not isinstance(x, list) or len(x) <= val
        raise _Unsupported(key)

    def _object_members(self, schema: Mapping[str, Any]) -> Check:
        props = {k: self.compile(v) for k, v in schema.get("properties", {}).items()}
        patterns = [
            (re.compile(p), self.compile(v)) for p, v in schema.get("patternProperties", {}).items()
        ]
        extra_schema = schema.get("additionalProperties", True)
        extra = self.compile(extra_schema)
        any_extra_ok = extra_schema is True

        def members(x: Any) -> bool:
            if not isinstance(x, dict):
                return True
            for k, v in x.items():
                check = props.get(k)
                matched = check is not None
                if check is not None and not check(v):
                    return False
                for rx, sub in patterns:
                    if rx.search(k):
                        matched = True
                        if not sub(v):
                            return False
                if not matched and not any_extra_ok and not extra(v):
                    return False
            return True

        return members

    def _array_items(self, schema: Mapping[str, Any]) -> Check:
        prefix = [self.compile(s) for s in schema.get("prefixItems", [])]
        rest = self.compile(schema.get("items", True))
        n = len(prefix)

        def items(x: Any) -> bool:
            if not isinstance(x, list):
                return True
            for check, v in zip(prefix, x, strict=False):
                if not check(v):
                    return False
            return all(rest(v) for v in x[n:])

        return items


@cache
def _fast_checker(schema_name: str) -> Check:
    """A fast valid/invalid predicate for a shipped schema (jsonschema when it cannot compile).

    It accepts exactly what :func:`validate_json` accepts, so only rejected documents need the
    slower pass that explains why.
    """
    schema = load_schema(schema_name)
    try:
        if any(isinstance(s, dict) and "x-schema" in s for s in schema.get("properties", {}).values()):
            raise _Unsupported("x-schema")
        return _Compiler(schema).compile(schema)
    except _Unsupported:
        slow: Check = lambda x: not validate_json(schema_name, x)  # noqa: E731
        return slow


# ----------------------------------------------------------------------------- sample JSONs

_SUFFIX_TOL = 1e-9


def _sample_consistency(rel: str, doc: dict[str, Any]) -> list[str]:
    """Name and label consistency of a schema-valid per-sample JSON."""
    out: list[str] = []
    sid = doc["sample_id"]
    stem = rel.rsplit("/", 1)[-1].removesuffix(".json")
    if stem != sid:
        out.append(f"sample_id '{sid}' does not match the file name '{stem}.json'")
    if not doc["image"].startswith(sid + "."):
        out.append(f"image '{doc['image']}' is not named after sample_id '{sid}'")
    folder = rel.rsplit("/", 1)[0] if "/" in rel else ""
    if doc["image_path"] != (f"{folder}/{doc['image']}" if folder else doc["image"]):
        out.append(f"image_path '{doc['image_path']}' is not beside the JSON ({rel})")
    prefix = f"{doc['city_id']}_b{doc['block_x']:02d}_{doc['block_y']:02d}_s"
    if not sid.startswith(prefix) or int(sid[len(prefix):]) != doc["sample_index"]:
        out.append(f"sample_id '{sid}' disagrees with city_id/block_x/block_y/sample_index")
    lab = doc["labels"]
    if abs(lab["x_uccs"] - lab["x_norm"]) > _SUFFIX_TOL or abs(lab["y_uccs"] + lab["y_norm"]) > (
        _SUFFIX_TOL
    ):
        out.append("labels.x_uccs/y_uccs are not (x_norm, -y_norm)")
    theta = (360.0 - doc["heading_deg"]) % 360.0
    d = abs(theta - doc["theta_deg"]) % 360.0
    if min(d, 360.0 - d) > 1e-6:
        out.append(f"theta_deg {doc['theta_deg']} is not (360 - heading_deg) % 360 = {theta}")
    rad = math.radians(doc["theta_deg"])
    if abs(lab["x_cosa"] - math.cos(rad)) > 1e-6 or abs(lab["y_sina"] - math.sin(rad)) > 1e-6:
        out.append("labels.x_cosa/y_sina are not (cos, sin) of theta_deg")
    return out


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
    check = _fast_checker("sample")
    errors: list[str] = []
    pending = 0
    for rel in paths:
        pending += 1
        if progress is not None and pending >= 1000:
            progress(pending)
            pending = 0
        try:
            doc = json.loads((root / rel).read_bytes())
        except OSError as exc:
            errors.append(f"{rel}: cannot be read ({exc.strerror or exc})")
            continue
        except ValueError as exc:
            errors.append(f"{rel}: not valid JSON ({exc})")
            continue
        if check(doc):
            found = _sample_consistency(rel, doc)
        else:
            found = validate_json("sample", doc) or ["invalid (no detail)"]
        errors.extend(f"{rel}: {m}" for m in found)
        if max_errors is not None and len(errors) >= max_errors:
            errors = errors[:max_errors]
            errors.append(f"stopped after {max_errors} errors")
            break
    if progress is not None and pending:
        progress(pending)
    return errors


# ----------------------------------------------------------------------------- tables

_COLUMN_KEYWORDS = frozenset(
    {"type", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "enum", "const",
     "pattern", "minLength", "maxLength"}
)  # fmt: skip
_BOUNDS: dict[str, tuple[Callable[[Any, float], Any], str]] = {
    "minimum": (lambda s, b: s < b, "is less than the minimum of"),
    "maximum": (lambda s, b: s > b, "is greater than the maximum of"),
    "exclusiveMinimum": (lambda s, b: s <= b, "is less than or equal to the minimum of"),
    "exclusiveMaximum": (lambda s, b: s >= b, "is greater than or equal to the maximum of"),
}


def _flatten(root: Mapping[str, Any], schema: Mapping[str, Any]) -> dict[str, Any]:
    """A column schema with local ``$ref`` and ``allOf`` merged in (later keys win)."""
    out: dict[str, Any] = {}
    if "$ref" in schema:
        out.update(_flatten(root, _pointer(root, schema["$ref"])))
    for sub in schema.get("allOf", []):
        out.update(_flatten(root, sub))
    out.update({k: v for k, v in schema.items() if k not in ("$ref", "allOf")})
    return out


def _semantic(sub: Mapping[str, Any]) -> set[str]:
    return {k for k in sub if k not in _ANNOTATIONS and not k.startswith("x-")}


def _fmt(value: Any) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


class _ColumnReport:
    """Collects at most one message per failing rule of a column."""

    def __init__(self, col: str, series: pd.Series) -> None:
        self.col = col
        self.series = series
        self.messages: list[str] = []

    def fail(self, mask: Any, problem: str, values: pd.Series | None = None) -> None:
        arr = np.asarray(mask, dtype=bool)
        n = int(arr.sum())
        if not n:
            return
        i = int(arr.argmax())
        shown = (values if values is not None else self.series).iloc[i]
        more = f" (and {n - 1} more rows)" if n > 1 else ""
        self.messages.append(f"row {i}: {self.col}: {_fmt(shown)} {problem}{more}")


def _check_column(root: Mapping[str, Any], col: str, series: pd.Series) -> list[str]:
    """Vectorised checks of one column against its (row-schema) property schema."""
    sub = _flatten(root, root["properties"][col])
    types_raw = sub.get("type")
    types = [types_raw] if isinstance(types_raw, str) else list(types_raw or [])
    nullable = "null" in types
    kinds = [t for t in types if t != "null"]
    if not _semantic(sub) <= _COLUMN_KEYWORDS or len(kinds) != 1:
        return _check_column_slow(root, col, series, sub)
    kind = kinds[0]
    rep = _ColumnReport(col, series)
    null = series.isna().to_numpy()
    if not nullable:
        rep.fail(null, f"is missing (the column needs a {kind})")
    present = ~null
    options = sub["enum"] if "enum" in sub else ([sub["const"]] if "const" in sub else None)
    if kind in ("number", "integer"):
        if pd.api.types.is_bool_dtype(series):
            rep.fail(present, f"is not of type '{kind}'")
            return rep.messages
        num = pd.to_numeric(series, errors="coerce").astype(float)
        vals = num.to_numpy()
        rep.fail(present & np.isnan(vals), f"is not of type '{kind}'")
        finite = np.isfinite(vals)
        rep.fail(present & np.isinf(vals), "is not a finite number")
        if kind == "integer":
            with np.errstate(invalid="ignore"):
                rep.fail(finite & (np.mod(vals, 1.0) != 0), "is not of type 'integer'")
        for key, (bad, words) in _BOUNDS.items():
            if key in sub:
                with np.errstate(invalid="ignore"):
                    rep.fail(finite & bad(vals, float(sub[key])), f"{words} {sub[key]}")
        if options is not None:
            nums = [float(o) for o in options if _is_number(o)]
            rep.fail(finite & ~np.isin(vals, nums), f"is not one of {options!r}")
        return rep.messages
    if kind == "boolean":
        ok = series.map(lambda v: isinstance(v, (bool, np.bool_)) or v in ("true", "false"))
        rep.fail(present & ~ok.to_numpy(dtype=bool), "is not of type 'boolean'")
        return rep.messages
    if kind != "string":
        return _check_column_slow(root, col, series, sub)
    text = series.where(~series.isna(), "").astype(str)
    if options is not None:
        rep.fail(present & ~text.isin([o for o in options if isinstance(o, str)]).to_numpy(),
                 f"is not one of {options!r}")  # fmt: skip
    lengths = text.str.len().to_numpy()
    if "minLength" in sub:
        rep.fail(present & (lengths < sub["minLength"]), f"is shorter than {sub['minLength']}")
    if "maxLength" in sub:
        rep.fail(present & (lengths > sub["maxLength"]), f"is longer than {sub['maxLength']}")
    if "pattern" in sub:
        matches = text.str.contains(sub["pattern"], regex=True).to_numpy(dtype=bool)
        rep.fail(present & ~matches, f"does not match {sub['pattern']!r}")
    return rep.messages


def _check_column_slow(
    root: Mapping[str, Any], col: str, series: pd.Series, sub: Mapping[str, Any]
) -> list[str]:
    """jsonschema over the column's distinct values, for keywords without a vectorised form."""
    check = Draft202012Validator({"$defs": root.get("$defs", {}), **sub})
    values = [None if v is None or (isinstance(v, float) and math.isnan(v)) else v
              for v in series.astype(object).tolist()]  # fmt: skip
    rep = _ColumnReport(col, series)
    seen: dict[str, str | None] = {}
    first: dict[str, list[int]] = {}
    for i, v in enumerate(values):
        key = repr(v)
        if key not in seen:
            err = next(iter(check.iter_errors(v)), None)
            seen[key] = err.message if err is not None else None
        msg = seen[key]
        if msg is not None:
            first.setdefault(msg, []).append(i)
    for msg, rows in first.items():
        mask = np.zeros(len(values), dtype=bool)
        mask[rows] = True
        rep.messages.append(
            f"row {rows[0]}: {col}: {msg}" + (f" (and {len(rows) - 1} more rows)" * (len(rows) > 1))
        )
    return rep.messages


def validate_table(schema_name: str, df: pd.DataFrame, *, max_errors: int = 20) -> list[str]:
    """Errors of a table against a row schema: column set and order, then every column.

    Rows are numbered from 0 (the first data row); each failing rule is reported once, with
    the first offending row and how many more rows fail it.
    """
    schema = load_schema(schema_name)
    required: list[str] = list(schema["x-columns"])
    optional: list[str] = list(schema.get("x-optional-columns", []))
    present = [str(c) for c in df.columns]
    errors: list[str] = []
    dupes = sorted({c for c in present if present.count(c) > 1})
    if dupes:
        errors.append(f"duplicate column(s) {', '.join(dupes)}")
    missing = [c for c in required if c not in present]
    if missing:
        errors.append(f"missing column(s) {', '.join(missing)}")
    extra = [c for c in present if c not in required and c not in optional]
    if extra:
        errors.append(f"unknown column(s) {', '.join(extra)} (expected: {', '.join(required)})")
    got = [c for c in present if c in required]
    want = [c for c in required if c in present]
    if got != want:
        errors.append(f"columns out of order: expected {', '.join(want)}; got {', '.join(got)}")
    for col in dict.fromkeys(c for c in present if c in schema["properties"] and c not in dupes):
        errors.extend(_check_column(schema, col, df[col]))
        if len(errors) > max_errors:
            break
    for col in schema.get("x-unique", []):
        if col in present and col not in dupes and len(errors) <= max_errors:
            dup = df[col].duplicated(keep="first").to_numpy()
            rep = _ColumnReport(col, df[col])
            rep.fail(dup, "is not unique (it appears in an earlier row)")
            errors.extend(rep.messages)
    if len(errors) > max_errors:
        errors = [*errors[:max_errors], f"... more errors not shown (max_errors={max_errors})"]
    return errors


def _string_columns(schema: Mapping[str, Any]) -> list[str]:
    out = []
    for col, sub in schema.get("properties", {}).items():
        t = _flatten(schema, sub).get("type")
        if t == "string" or (isinstance(t, list) and "string" in t):
            out.append(col)
    return out


def validate_csv(schema_name: str, path: Path, *, max_errors: int = 20) -> list[str]:
    """Read a CSV table (string columns kept as text) and validate it with :func:`validate_table`."""
    if not path.is_file():
        return [f"{path.name}: file is missing"]
    schema = load_schema(schema_name)
    try:
        df = pd.read_csv(
            path,
            dtype=dict.fromkeys(_string_columns(schema), str),
            keep_default_na=False,
            na_values=[""],
        )
    except (ValueError, pd.errors.ParserError) as exc:
        return [f"{path.name}: cannot be read as CSV ({exc})"]
    return validate_table(schema_name, df, max_errors=max_errors)


# ----------------------------------------------------------------------------- whole dataset


def _read_json(root: Path, rel: str) -> tuple[Any, list[str]]:
    try:
        return json.loads((root / rel).read_text()), []
    except OSError as exc:
        return None, [f"{rel}: cannot be read ({exc.strerror or exc})"]
    except ValueError as exc:
        return None, [f"{rel}: not valid JSON ({exc})"]


def validate_dataset(
    root: Path, *, progress: ProgressFn | None = None, max_errors: int = 20
) -> list[str]:
    """Errors of a whole dataset: manifest, city records and sidecars, tables, sample JSONs."""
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
        meta = pd.read_csv(meta_path, usecols=["json_path"], dtype=str, keep_default_na=False)
        errors += validate_sample_jsons(root, meta["json_path"], progress=progress)
    return errors
