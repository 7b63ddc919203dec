"""Access to the JSON Schemas in ``schemas/`` and one-line descriptions of validation errors.

Two documents the toolkit writes are external formats with no schema here:
:data:`EXTERNAL_FORMATS` names them and the library that validates them instead.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # jsonschema is imported when a validator is first made
    from jsonschema import Draft202012Validator
    from jsonschema.exceptions import ValidationError

__all__ = ["EXTERNAL_FORMATS", "describe_error", "load_schema", "schema_dir", "validator"]

#: Documents in external formats, each validated by its own library when written (and in
#: tests), not by a JSON Schema of ``schemas/``.
EXTERNAL_FORMATS: dict[str, str] = {
    "croissant.json (bearing-data croissant, publish)": "mlcroissant.Dataset (Croissant 1.1)",
    "STAC catalog (bearing-data stac)": "pystac validate_all (the JSON Schemas pystac ships)",
}


def schema_dir() -> Path:
    """Folder holding the shipped schemas."""
    return Path(__file__).resolve().parent / "_schemas"


@cache
def load_schema(name: str) -> dict[str, Any]:
    """A schema by file stem, e.g. ``sample`` for ``schemas/sample.schema.json``."""
    result: dict[str, Any] = json.loads((schema_dir() / f"{name}.schema.json").read_text())
    return result


@cache
def validator(name: str) -> Draft202012Validator:
    """A compiled validator for a shipped schema."""
    from jsonschema import Draft202012Validator

    return Draft202012Validator(load_schema(name))


def _location(error: ValidationError) -> str:
    parts: list[str] = []
    for p in error.absolute_path:
        parts.append(f"[{p}]" if isinstance(p, int) else (f".{p}" if parts else str(p)))
    return "".join(parts) or "top level"


def describe_error(error: ValidationError) -> str:
    """One line naming the offending key and what is allowed."""
    where = _location(error)
    if error.validator == "additionalProperties":
        schema = error.schema if isinstance(error.schema, dict) else {}
        allowed = sorted(schema.get("properties", {}))
        extra = (
            sorted(set(error.instance) - set(allowed)) if isinstance(error.instance, dict) else []
        )
        return f"unknown key '{', '.join(extra)}' at {where} (allowed: {', '.join(allowed)})"
    if error.validator == "oneOf" and isinstance(error.instance, dict):
        return f"{where} needs exactly one of 'image' or 'synthetic'"
    return f"{where}: {error.message}"
