"""JSON documents against ``schemas/``: :func:`validate_json` (jsonschema, one-line messages)
and the fast gate (fastjsonschema) that answers valid/invalid before jsonschema words the
rejected.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Sequence
from functools import cache
from typing import Any

import fastjsonschema

from bearing_data.io.codecs import fast_json_loads
from bearing_data.schemas import describe_error, load_schema, validator

__all__ = ["validate_json"]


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


#: Bytes to a digit mask: digits to "0", "." kept, anything else to " ".
def _loads(data: bytes) -> tuple[Any, bool]:
    """A parsed JSON document and whether it is known to be free of NaN/Infinity (so the
    schema gate need not walk it again); ``ValueError`` when it is not JSON.

    orjson first (about 5x faster than ``json``): it accepts a subset of what ``json``
    accepts (no NaN, Infinity, lone surrogates or out-of-range numbers) and reads that
    subset to the same values (integers past 64 bits aside: such documents skip it). What it
    refuses, ``json`` reads (or refuses) as before, and the caller looks for non-finite
    numbers (``json`` reads ``NaN``, but also ``1e400``, as a float).
    """
    try:
        return fast_json_loads(data), True
    except ValueError:
        return json.loads(data), False
