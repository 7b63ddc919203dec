"""The dataset to publish: its tables read once, what each published column and part is, and
the dataset's own files read (or sized) with one error for a missing one.

Splits come from the ``split`` column written by ``bearing-data split``: ``val`` becomes the
Hub's ``validation``, ``excluded`` samples are not published, and without a split column
every sample is published as one ``train`` split (the card says so).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, TypeVar

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.dataset import dataset_files
from bearing_data.errors import DatasetError
from bearing_data.io.manifest import read_manifest
from bearing_data.io.staging import relkey, safe_relpath
from bearing_data.io.tables import infer_column_kind
from bearing_data.parallel import Executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.schemas import load_schema
from bearing_data.validation import check_dataset

__all__ = [
    "HUB_NAMES",
    "HUB_SPLITS",
    "SAMPLE_JSON",
    "TILES_CONFIG",
    "TILE_SLOTS",
    "VIEWS",
    "Column",
    "Part",
    "Source",
    "file_size",
    "load_source",
    "map_units",
    "read_file",
    "require_dataset",
    "split_rows",
    "table_columns",
    "tile_id",
    "validation_summary",
]

#: Dataset split -> Hub split name (the Hub calls ``val`` ``validation``), in split order.
HUB_NAMES: dict[str, str] = {s: {"val": "validation"}.get(s, s) for s in layout.SPLITS}
#: Hub split names, in order.
HUB_SPLITS: tuple[str, ...] = tuple(HUB_NAMES.values())
#: Published views: config name -> the metadata.csv column holding the query image.
VIEWS: dict[str, str] = {
    "satellite-view": "sat_path",
    "uav-view": "uav_path",
    "query-view": "query_path",
}
TILES_CONFIG = "tiles"
TILE_SLOTS: tuple[str, ...] = ("p1", "p2", "p3", "p4")

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Column:
    """A published column: name, kind (image, string, int64, float64, bool), description."""

    name: str
    kind: str
    description: str = ""


#: The per-sample JSON document, published verbatim by both formats.
SAMPLE_JSON = Column("sample_json", "string", "The per-sample JSON document, verbatim.")


@dataclass(frozen=True)
class Part:
    """One config/split as staged: its rows and files (POSIX paths in the staged folder)."""

    config: str
    split: str
    rows: int
    files: tuple[str, ...]
    nbytes: int = 0  # Arrow size of the rows (the card's num_bytes)


@dataclass
class Source:
    """What staging reads from a dataset, loaded once."""

    root: Path
    manifest: dict[str, Any]
    meta: pd.DataFrame  # metadata.csv as text, published rows only
    hub_split: NDArray[np.object_]  # Hub split of each row of ``meta``
    label_columns: list[Column]
    tiles: pd.DataFrame  # tiles.csv as text
    tile_ids: dict[str, str]  # tile path -> tile id
    views: dict[str, str]  # config -> query path column, views present
    has_split: bool
    excluded: int
    notes: list[str]


def require_dataset(root: Path) -> None:
    """A DatasetError unless ``root`` has a manifest (checked before anything is written)."""
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "give the folder made by 'bearing-data build'",
        )


def validation_summary(root: Path, progress: Progress | None = None) -> tuple[bool, int, list[str]]:
    """Run :func:`~bearing_data.validation.check_dataset`: whether it passed, how many
    problems it found, and the one-line messages of those it listed."""
    report = check_dataset(root, progress=progress or NULL_PROGRESS)
    return report.ok, report.total, [f.message for f in report.findings]


def _read_text_table(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise DatasetError(
            f"'{path}' is missing", "build the dataset first (bearing-data build / tile / sample)"
        )
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def _schema_kinds(schema_name: str) -> dict[str, tuple[str, str]]:
    """Column -> (kind, description) from a table's JSON Schema."""
    kinds = {"integer": "int64", "number": "float64", "string": "string", "boolean": "bool"}
    out: dict[str, tuple[str, str]] = {}
    for name, prop in load_schema(schema_name).get("properties", {}).items():
        if isinstance(prop, dict):
            t = prop.get("type")
            t = next((x for x in t if x != "null"), "string") if isinstance(t, list) else t
            out[name] = (kinds.get(str(t), "string"), str(prop.get("description", "")))
    return out


def table_columns(df: pd.DataFrame, schema_name: str, skip: Iterable[str]) -> list[Column]:
    """The published label columns of a table: every column but ``skip`` and the paths,
    typed by the table's schema (or inferred from the values)."""
    known = _schema_kinds(schema_name)
    skipped = set(skip)
    cols: list[Column] = []
    for name in df.columns:
        if name in skipped or name.endswith("_path"):
            continue
        kind, desc = known.get(name, (None, ""))
        cols.append(Column(name, kind or infer_column_kind(df[name].to_numpy(dtype=str)), desc))
    return cols


def _hub_splits(meta: pd.DataFrame) -> tuple[pd.DataFrame, NDArray[np.object_], int]:
    """The published rows of ``metadata.csv`` (``excluded`` dropped), their Hub split, and
    how many were excluded."""
    raw = meta[layout.SPLIT_COLUMN].to_numpy(dtype=str)
    bad = sorted(set(raw) - {*HUB_NAMES, layout.EXCLUDED})
    if bad:
        raise DatasetError(
            f"metadata.csv's split column has the value(s) {', '.join(map(repr, bad))}",
            f"re-run bearing-data split (values: {', '.join((*layout.SPLITS, layout.EXCLUDED))})",
        )
    keep = raw != layout.EXCLUDED
    hub_split = np.array([HUB_NAMES[s] for s in raw[keep]], dtype=object)
    return meta[keep].reset_index(drop=True), hub_split, int((~keep).sum())


def load_source(root: Path) -> Source:
    """Read the manifest and tables of the dataset at ``root`` (DatasetError if unusable)."""
    require_dataset(root)
    manifest = read_manifest(root)
    meta = _read_text_table(root / layout.METADATA)
    if not len(meta):
        raise DatasetError(f"'{root / layout.METADATA}' has no samples", "sample the dataset first")
    needed = ["sample_id", "sat_path", "json_path", *(f"{s}_path" for s in TILE_SLOTS)]
    missing = [c for c in needed if c not in meta.columns]
    if missing:
        raise DatasetError(
            f"metadata.csv lacks the column(s) {', '.join(missing)}", "rebuild the dataset"
        )
    notes: list[str] = []
    has_split = layout.SPLIT_COLUMN in meta.columns
    excluded = 0
    if has_split:
        meta, hub_split, excluded = _hub_splits(meta)
    else:
        hub_split = np.full(len(meta), HUB_SPLITS[0], dtype=object)
        notes.append(
            "metadata.csv has no split column: every sample is published in one train split "
            "(run bearing-data split first for train / validation / test)"
        )
    if not len(meta):
        raise DatasetError("every sample of the dataset is excluded", "re-run bearing-data split")
    tiles = _read_text_table(root / layout.TILES_TABLE)
    if not {"tile_id", "path"} <= set(tiles.columns):
        raise DatasetError("tiles.csv lacks the tile_id or path column", "rebuild the dataset")
    views = {"satellite-view": VIEWS["satellite-view"]}
    for config in ("uav-view", "query-view"):  # the views some samples have
        column = VIEWS[config]
        if column in meta.columns and (meta[column] != "").any():
            views[config] = column
    _check_paths(root, meta, tiles, views)
    return Source(
        root=root,
        manifest=manifest,
        meta=meta,
        hub_split=hub_split,
        label_columns=table_columns(meta, "metadata", skip=(layout.SPLIT_COLUMN, "sample_id")),
        tiles=tiles,
        tile_ids=dict(zip(tiles["path"], tiles["tile_id"], strict=True)),
        views=views,
        has_split=has_split,
        excluded=excluded,
        notes=notes,
    )


def _check_paths(
    root: Path, meta: pd.DataFrame, tiles: pd.DataFrame, views: dict[str, str]
) -> None:
    """Refuse, before anything is staged, a file to publish that leaves the dataset root
    (``--force`` overrides validation findings, never this)."""
    columns = dict.fromkeys(["json_path", *(f"{s}_path" for s in TILE_SLOTS), *views.values()])
    for column in columns:
        dataset_files(root, (p for p in dict.fromkeys(meta[column]) if p))
    dataset_files(root, (p for p in dict.fromkeys(tiles["path"]) if p), table=layout.TILES_TABLE)


def tile_id(src: Source, path: str) -> str:
    """The id of the tile at dataset path ``path`` (its file stem if tiles.csv lacks it)."""
    return src.tile_ids.get(path) or PurePosixPath(path).stem


def split_rows(src: Source, query_col: str) -> dict[str, NDArray[np.intp]]:
    """Rows of each Hub split that have a query image in ``query_col`` (empty splits left out)."""
    has_query = src.meta[query_col].to_numpy(dtype=str) != ""
    out: dict[str, NDArray[np.intp]] = {}
    for split in HUB_SPLITS:
        rows = np.flatnonzero((src.hub_split == split) & has_query)
        if len(rows):
            out[split] = rows
    return out


def _unreadable(rel: str, exc: OSError) -> DatasetError:
    return DatasetError(
        f"cannot read '{rel}' of the dataset ({exc.strerror or exc})",
        "run bearing-data validate to find missing files",
    )


def read_file(root: Path, rel: str) -> bytes:
    """The bytes of a dataset file (a DatasetError naming it if it cannot be read)."""
    try:
        return (root / safe_relpath(rel)).read_bytes()
    except OSError as exc:
        raise _unreadable(rel, exc) from None


def file_size(root: Path, rel: str) -> int:
    """Size of a dataset file, from ``stat`` (a missing one fails here, before any write)."""
    relkey(rel)  # refuses a path that escapes the dataset (string operations only)
    try:
        return os.stat(os.path.join(root, rel)).st_size
    except OSError as exc:
        raise _unreadable(rel, exc) from None


def map_units(
    ex: Executor, fn: Callable[[T], R], tasks: Sequence[T], done: Callable[[int, R], None]
) -> list[R]:
    """``ex.map``; when a unit fails, the units still running end before the error goes on
    (and the stage is removed), so none writes into a removed stage."""
    try:
        return ex.map(fn, tasks, done)
    except Exception:
        with suppress(Exception):
            ex.close()
        raise
