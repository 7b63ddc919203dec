"""Per-sample JSON files: schema, name and label consistency, and agreement with their
``metadata.csv`` row (``samples.match``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.validation.documents import _fast_reject, _fast_schema, validate_json
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _TOL, _num, _text
from bearing_data.validation.tables import _shown

__all__ = ["validate_sample_jsons"]

#: Files checked between two progress reports.
_PROGRESS_STEP = 1000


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
    progress: Progress = NULL_PROGRESS,
    max_errors: int | None = None,
) -> list[str]:
    """Errors of many per-sample JSON files (dataset-relative ``paths``), each prefixed by path.

    ``progress`` is advanced every 1,000 files (and once for the rest).
    """
    rels = list(paths)
    progress.start("checking sample JSONs", len(rels))
    errors: list[str] = []
    checked = 0
    for rel in rels:
        doc, found = _read_json(root, rel)
        if not found:
            found = [f"{rel}: {issue.message}" for issue in _sample_issues(rel, doc)]
        errors += found
        checked += 1
        if checked % _PROGRESS_STEP == 0:
            progress.advance(_PROGRESS_STEP)
        if max_errors is not None and len(errors) >= max_errors:
            errors = errors[:max_errors]
            errors.append(f"stopped after {max_errors} errors")
            break
    if checked % _PROGRESS_STEP:
        progress.advance(checked % _PROGRESS_STEP)
    return errors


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
    ("query_path", "query_path", lambda d: d.get("query_path") or ""),
    ("weather.image_path", "weather_path", lambda d: (d.get("weather") or {}).get("image_path")),
)


def _check_sample_match(
    col: _Collector,
    meta: pd.DataFrame,
    rows: Sequence[int],
    rels: Sequence[str],
    columns: Sequence[Sequence[Any]],
) -> None:
    """``samples.match``: the fields of every valid per-sample JSON against its metadata row
    (``rows``, ``rels``: each JSON's row and path; ``columns``: its :data:`_MATCH` fields, one
    sequence per field)."""
    if not rows:
        return
    at = np.array(rows, dtype=np.intp)
    for (label, column, _), got in zip(_MATCH, columns, strict=True):
        if column in meta.columns:
            _match_column(col, meta, at, rels, label, column, got)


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
