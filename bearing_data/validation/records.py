"""The manifest, city records, sidecars and CSV tables of a dataset into findings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.dataset import city_ids
from bearing_data.errors import BearingDataError
from bearing_data.geometry import GridSpec
from bearing_data.io.codecs import fast_json_loads
from bearing_data.sources.georef import Georeference
from bearing_data.validation.documents import (
    _fast_reject,
    _fast_schema,
    validate_json,
)
from bearing_data.validation.files import _escape_reason, _Refs
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _City, _Rows
from bearing_data.validation.tables import read_csv_table, table_issues

__all__: list[str] = []  # helpers of check_dataset, no public names


def _load_json(root: Path, rel: str, col: _Collector, check: str) -> Any:
    """A JSON document, or None after a finding when it is unreadable (missing: files.exist)."""
    return _load_json_doc(root, rel, col, check)[0]


def _load_json_doc(root: Path, rel: str, col: _Collector, check: str) -> tuple[Any, bool]:
    """:func:`_load_json`, and whether the document is known to hold no NaN/Infinity (read
    by orjson, which refuses them; what it refuses is read by ``json`` as before)."""
    path = root / rel
    if not path.is_file():
        col.add("files.exist", rel, "no such file", "the file the dataset layout names")
        return None, False
    try:
        return fast_json_loads(path.read_bytes()), True
    except ValueError:  # what orjson refuses or may read differently: json decides below
        pass
    except OSError as exc:
        col.add(check, rel, f"unreadable or not JSON ({exc})", "a JSON document")
        return None, False
    try:
        return json.loads(path.read_text(encoding="utf-8")), False
    except (OSError, ValueError) as exc:
        col.add(check, rel, f"unreadable or not JSON ({exc})", "a JSON document")
        return None, False


def _schema_findings(
    col: _Collector, check: str, rel: str, name: str, doc: Any, *, finite: bool = False
) -> bool:
    """Schema findings of one document (fast gate; jsonschema words the rejected); True when
    it is valid (``finite``: the caller knows it holds no NaN/Infinity)."""
    why = (_fast_schema if finite else _fast_reject)(name)(doc)
    if why is None:
        return True
    messages = validate_json(name, doc) or [f"{why} (fastjsonschema)"]
    for m in messages:
        col.add(check, rel, m, f"valid against {name}.schema.json")
    return not messages


def _check_cities(root: Path, col: _Collector, refs: _Refs) -> dict[str, _City]:
    """City records and sidecars against their schemas; the usable cities by id."""
    cities: dict[str, _City] = {}
    for cid in city_ids(root):
        rel = layout.city_record(cid)
        record = _load_json(root, rel, col, "schema.city")
        if record is None:
            continue
        usable = _schema_findings(col, "schema.city", rel, "city", record)
        if usable and record["city_id"] != cid:
            col.add("ids.city", rel, f"city_id {record['city_id']!r}", f"{cid!r} (its folder)")
            usable = False
        _check_sidecar(root, col, record)
        if not usable:
            continue
        for key in ("image", "dsm", "sidecar"):
            if isinstance(record.get(key), str):
                refs.setdefault(record[key], f"{rel} {key}")
        query = record.get("query")
        if isinstance(query, dict) and isinstance(query.get("image"), str):
            refs.setdefault(query["image"], f"{rel} query.image")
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


def _read_table(root: Path, col: _Collector, name: str, schema: str) -> pd.DataFrame | None:
    """One CSV table (None when it is missing, for the file checks to report, or unreadable)."""
    path = root / name
    if not path.is_file():
        return None
    try:
        return read_csv_table(schema, path)
    except (OSError, ValueError) as exc:
        col.add(f"schema.{schema}", name, f"unreadable as CSV ({exc})", "a CSV table")
        return None


def _table_findings(col: _Collector, name: str, schema: str, df: pd.DataFrame) -> None:
    """One table against its row schema: ``columns``, ``schema.{schema}``, ``ids.unique``."""
    rows = _Rows(col, name, df, _ID_COLUMN.get(schema))
    checks = {"columns": "columns", "cells": f"schema.{schema}", "unique": "ids.unique"}
    for issue in table_issues(schema, df):
        if issue.kind == "columns":
            col.add("columns", name, issue.problem, issue.expected)
        else:
            rows.flag(checks[issue.kind], issue.rows, issue.found, issue.expected)


def _check_sidecar(root: Path, col: _Collector, record: Any) -> None:
    """``schema.sidecar``: the sidecar a city record names, even a record that is itself
    invalid (a missing sidecar is left to ``files.exist``, an escaping path to ``paths.escape``)."""
    sidecar = record.get("sidecar") if isinstance(record, dict) else None
    if not isinstance(sidecar, str) or _escape_reason(sidecar) is not None:
        return
    if (root / sidecar).is_file():
        side = _load_json(root, sidecar, col, "schema.sidecar")
        if side is not None:
            _schema_findings(col, "schema.sidecar", sidecar, "sidecar", side)
