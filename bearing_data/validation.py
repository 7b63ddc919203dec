"""Validation of a dataset's JSON documents and CSV tables against the shipped schemas.

* :func:`validate_json` checks one document with ``jsonschema`` (plus: no NaN/Infinity, and
  top-level properties marked ``x-schema`` are checked against that schema too).
* :func:`validate_table` checks a table against a *row* schema: the column order from its
  ``x-columns``, then every column with vectorised pandas operations for ``type`` number,
  integer or string with ``minimum``/``maximum``/``exclusive*``/``pattern``, and ``x-unique``.
  A column using other keywords is checked by ``jsonschema`` over its distinct values.
* :func:`validate_sample_jsons` checks many per-sample JSON files: ``fastjsonschema`` (the
  schema compiled once to Python code) answers valid/invalid fast; only rejected files go
  through ``jsonschema`` for the messages. Name and label consistency (file name vs
  ``sample_id``, ``x_uccs = x_norm`` ...) is checked as well.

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

import fastjsonschema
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
def _fast_reject(schema_name: str) -> Callable[[Any], str | None]:
    """A fast gate: ``None`` where :func:`validate_json` finds no error, else a one-line reason.

    ``fastjsonschema`` does the schema; NaN/Infinity and ``x-schema`` properties are checked as
    in :func:`validate_json`. One known difference: fastjsonschema reads a pattern's ``$`` as
    the end of the string (ECMA 262), jsonschema (Python ``re``) also before a final newline.
    """
    draft7 = {**_draft7(load_schema(schema_name)), "$schema": _DRAFT7}
    check = fastjsonschema.compile(draft7, use_default=False)  # a gate fills in no defaults
    nested = {key: _fast_reject(inner) for key, inner in _nested(schema_name).items()}

    def reject(doc: Any) -> str | None:
        try:
            check(doc)
        except fastjsonschema.JsonSchemaValueException as exc:
            return exc.message
        bad = next(_non_finite(doc), None)
        for key, inner in nested.items():
            if bad is None and isinstance(doc, dict) and isinstance(doc.get(key), dict):
                bad = inner(doc[key])
        return bad

    return reject


# ----------------------------------------------------------------------------- sample JSONs

_TOL = 1e-9


def _read_json(root: Path, rel: str) -> tuple[Any, list[str]]:
    try:
        return json.loads((root / rel).read_text()), []
    except OSError as exc:
        return None, [f"{rel}: cannot be read ({exc.strerror or exc})"]
    except ValueError as exc:
        return None, [f"{rel}: not valid JSON ({exc})"]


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
    prefix = f"{doc['city_id']}_b{int(doc['block_x']):02d}_{int(doc['block_y']):02d}_s"
    if not sid.startswith(prefix) or int(sid[len(prefix) :]) != doc["sample_index"]:
        out.append(f"sample_id '{sid}' disagrees with city_id/block_x/block_y/sample_index")
    lab = doc["labels"]
    if abs(lab["x_uccs"] - lab["x_norm"]) > _TOL or abs(lab["y_uccs"] + lab["y_norm"]) > _TOL:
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
    reject = _fast_reject("sample")
    errors: list[str] = []
    pending = 0
    for rel in paths:
        pending += 1
        if progress is not None and pending >= 1000:
            progress(pending)
            pending = 0
        doc, found = _read_json(root, rel)
        if not found:
            why = reject(doc)
            if why is None:
                messages = _sample_consistency(rel, doc)
            else:  # jsonschema explains; it finds nothing only where the gate is stricter
                messages = validate_json("sample", doc) or [f"{why} (fastjsonschema)"]
            found = [f"{rel}: {m}" for m in messages]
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
_BOUNDS: dict[str, tuple[Callable[[Any, float], Any], str]] = {
    "minimum": (lambda s, b: s < b, "is less than the minimum of"),
    "maximum": (lambda s, b: s > b, "is greater than the maximum of"),
    "exclusiveMinimum": (lambda s, b: s <= b, "is less than or equal to the minimum of"),
    "exclusiveMaximum": (lambda s, b: s >= b, "is greater than or equal to the maximum of"),
}
_NUMBER_KEYS = frozenset({"type", *_BOUNDS})
_VECTORISED = {"number": _NUMBER_KEYS, "integer": _NUMBER_KEYS, "string": {"type", "pattern"}}


def _rows(col: str, series: pd.Series, mask: Any, problem: str) -> list[str]:
    """One message for the rows where ``mask`` is true (named by the first of them), or none."""
    arr = np.asarray(mask, dtype=bool)
    if not (n := int(arr.sum())):
        return []
    i = int(arr.argmax())
    value = series.iloc[i]
    shown = repr(value.item() if isinstance(value, np.generic) else value)
    return [f"row {i}: {col}: {shown} {problem}" + (f" (and {n - 1} more rows)" if n > 1 else "")]


def _check_column(schema: Mapping[str, Any], col: str, series: pd.Series) -> list[str]:
    """Vectorised checks of one column against its property schema, in jsonschema's words."""
    sub = schema["properties"][col]
    kind = sub.get("type")
    keys = {k for k in sub if k not in _ANNOTATIONS and not k.startswith("x-")}
    if not isinstance(kind, str) or not keys <= _VECTORISED.get(kind, set()):
        return _check_column_slow(schema, col, series)
    null = series.isna().to_numpy()
    out = _rows(col, series, null, f"is missing (the column needs a {kind})")
    if kind == "string":
        codes, uniques = pd.factorize(series)  # each distinct value is looked at once
        search = re.compile(sub.get("pattern", "")).search
        is_str = np.array([isinstance(u, str) for u in uniques] + [True])  # code -1: missing
        hits = np.array([not isinstance(u, str) or bool(search(u)) for u in uniques] + [True])
        out += _rows(col, series, ~is_str[codes], "is not of type 'string'")
        return out + _rows(col, series, ~hits[codes], f"does not match {sub.get('pattern')!r}")
    vals = pd.to_numeric(series, errors="coerce").to_numpy(dtype=float, copy=True)
    if series.dtype == object or pd.api.types.is_bool_dtype(series):
        vals[series.map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(dtype=bool)] = np.nan
    finite = np.isfinite(vals)
    out += _rows(col, series, ~null & np.isnan(vals), f"is not of type '{kind}'")
    out += _rows(col, series, np.isinf(vals), "is not a finite number")
    if kind == "integer":
        fraction = np.where(finite, vals, 0) % 1 != 0
        out += _rows(col, series, fraction, "is not of type 'integer'")
    for key, (bad, words) in _BOUNDS.items():
        if key in sub:
            out += _rows(col, series, finite & bad(vals, float(sub[key])), f"{words} {sub[key]}")
    return out


def _check_column_slow(schema: Mapping[str, Any], col: str, series: pd.Series) -> list[str]:
    """jsonschema over the column's distinct values, for keywords without a vectorised form."""
    check = Draft202012Validator({"$defs": schema.get("$defs", {}), **schema["properties"][col]})
    message: dict[str, str | None] = {}
    rows: dict[str, list[int]] = {}
    for i, v in enumerate(series.astype(object).tolist()):
        v = None if isinstance(v, float) and math.isnan(v) else v
        if repr(v) not in message:
            err = next(iter(check.iter_errors(v)), None)
            message[repr(v)] = None if err is None else err.message
        if (msg := message[repr(v)]) is not None:
            rows.setdefault(msg, []).append(i)
    more = {msg: f" (and {len(r) - 1} more rows)" if len(r) > 1 else "" for msg, r in rows.items()}
    return [f"row {r[0]}: {col}: {msg}{more[msg]}" for msg, r in rows.items()]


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
            errors += _rows(col, df[col], dup, "is not unique (it appears in an earlier row)")
    if len(errors) > max_errors:
        errors = [*errors[:max_errors], f"... more errors not shown (max_errors={max_errors})"]
    return errors


def validate_csv(schema_name: str, path: Path, *, max_errors: int = 20) -> list[str]:
    """Read a CSV table (string columns kept as text) and check it with :func:`validate_table`."""
    if not path.is_file():
        return [f"file is missing: {path}"]
    types = {col: sub.get("type") for col, sub in load_schema(schema_name)["properties"].items()}
    text = [c for c, t in types.items() if t == "string" or (isinstance(t, list) and "string" in t)]
    try:
        df = pd.read_csv(
            path, dtype=dict.fromkeys(text, str), keep_default_na=False, na_values=[""]
        )
    except (ValueError, pd.errors.ParserError) as exc:
        return [f"cannot be read as CSV: {exc}"]
    return validate_table(schema_name, df, max_errors=max_errors)


# ----------------------------------------------------------------------------- whole dataset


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
        meta = pd.read_csv(meta_path, dtype=str, keep_default_na=False)
        if "json_path" in meta.columns:
            errors += validate_sample_jsons(root, meta["json_path"], progress=progress)
    return errors
