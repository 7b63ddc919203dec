"""Publishing a dataset to the Hugging Face Hub: a staged, Hub-ready folder and its upload.

:func:`stage_hub_folder` writes the folder (``README.md`` dataset card and the data), and
:func:`publish` checks the inputs, refuses a dataset that fails validation (unless ``force``),
stages, and uploads with ``huggingface_hub`` (``create_repo`` then a resumable folder upload).

Two formats:

* ``parquet`` (default): one config per view, ``satellite-view`` and, when ``metadata.csv`` has
  UAV views (``uav_path``), ``uav-view``; each with the splits train / validation / test as
  ``data/{config}/{split}-{i:05d}-of-{n:05d}.parquet``. One row per sample: ``sample_id``, the
  query ``image`` (an ``{bytes, path}`` struct, the Hub's Image feature), the four tiles, every
  label column of ``metadata.csv`` and the per-sample JSON verbatim (``sample_json``). Tiles are
  published once, as the ``tiles`` config (one row per tile, split ``train``), and referenced
  by id (``p1_tile`` .. ``p4_tile``): embedding the four tiles in every row makes a dataset
  about five times larger (Bearing-UAV-90K: 360,000 copies of 1,024 tiles), so it is opt-in
  (``tiles="embed"``: image columns ``p1`` .. ``p4``). Row groups hold 100 rows, shards stay
  below ``max_shard_mb`` (500 MB), so 90,000 samples make a handful of files. The shards'
  row ranges are planned from the files' sizes before any is written, so each shard is a work
  unit (``scheduler``: inline, a process pool or Dask) and the staged bytes are the same for
  any number of workers.
* ``imagefolder``: for small datasets, the image files themselves plus a ``metadata.csv`` per
  config and split (``{config}/{split}/metadata.csv``), whose ``file_name`` column is the query
  and ``p1_file_name`` .. ``p4_file_name`` the tiles, so ``load_dataset`` gives five image
  columns. The tiles a split uses are copied into that split's folder (ImageFolder resolves
  file names inside the metadata file's folder only).

Splits come from the ``split`` column written by ``bearing-data split`` (``val`` becomes the
Hub's ``validation``; ``excluded`` samples are not published). Without a split column every
sample is published as one ``train`` split and the card says so. The staged bytes depend only
on the dataset and the options (no timestamps; pyarrow writes with fixed options), so staging
the same dataset twice gives identical files.

``pyarrow`` and ``huggingface_hub`` are optional (``pip install 'bearing-data[publish]'``) and
imported only here, when a dataset is published. The token comes from
``huggingface_hub.get_token()`` (``HF_TOKEN`` or the login file) and is never printed, logged
or written.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import os
import re
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import ModuleType
from typing import Any, TypeVar

import numpy as np
import pandas as pd
import yaml
from numpy.typing import NDArray

from bearing_data import __version__, layout
from bearing_data.errors import (
    BearingDataError,
    DatasetError,
    MissingDependencyError,
    OutputPathError,
    ParameterError,
)
from bearing_data.manifest import read_manifest
from bearing_data.output import (
    FileRecord,
    Stage,
    check_output_root,
    hash_file,
    relkey,
    safe_relpath,
    staged,
    write_atomic,
)
from bearing_data.parallel import Executor, Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.schemas import load_schema

__all__ = [
    "DEFAULT_LICENSE",
    "DEFAULT_MAX_SHARD_MB",
    "FORMATS",
    "HUB_SPLITS",
    "ROWS_PER_GROUP",
    "STAGING_MARKER",
    "TILES_CONFIG",
    "TILE_MODES",
    "TOKEN_MISSING",
    "VIEWS",
    "HubError",
    "Part",
    "PublishReport",
    "check_repo_id",
    "default_out",
    "find_token",
    "publish",
    "size_category",
    "stage_hub_folder",
    "upload_folder",
    "validation_summary",
]

FORMATS: tuple[str, ...] = ("parquet", "imagefolder")
TILE_MODES: tuple[str, ...] = ("table", "embed")
#: No permission implied: the imagery's own licence decides what others may do.
DEFAULT_LICENSE = "other"
DEFAULT_MAX_SHARD_MB = 500.0
ROWS_PER_GROUP = 100
#: Hub split names, in order; metadata.csv's ``val`` is published as ``validation``.
HUB_SPLITS: tuple[str, ...] = ("train", "validation", "test")
_SPLIT_NAMES = {"train": "train", "val": "validation", "test": "test"}
_EXCLUDED = "excluded"
#: Published views: config name -> the metadata.csv column holding the query image.
VIEWS: dict[str, str] = {"satellite-view": "sat_path", "uav-view": "uav_path"}
TILES_CONFIG = "tiles"
TILE_SLOTS: tuple[str, ...] = ("p1", "p2", "p3", "p4")
#: Left in the staged folder (never uploaded): what was staged, for ``--resume``.
STAGING_MARKER = ".bearing-publish.json"
#: ImageFolder stages one file per image; above this, Parquet is the only sensible format.
MAX_IMAGEFOLDER_FILES = 50_000
TOKEN_MISSING = (
    "no Hugging Face token found: run `huggingface-cli login` (`hf auth login` with "
    "huggingface_hub 1.0 or later) or set HF_TOKEN"
)
_LICENSE_RE = re.compile(r"^[a-z0-9][a-z0-9.+-]*$")
_PREFETCH = 4
_UNIQUE_COLUMNS = frozenset({"sample_id", "tile_id", "sample_json"})
_READ_THREADS = 4

T = TypeVar("T")
R = TypeVar("R")


class HubError(BearingDataError):
    """The Hub cannot be used: no token, or a request that failed (exit code 1)."""


# ----------------------------------------------------------------------------- dependencies


def _import_pyarrow() -> tuple[ModuleType, ModuleType]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise MissingDependencyError("pyarrow", "publish") from None
    return pa, pq


def _import_hub() -> ModuleType:
    try:
        import huggingface_hub
    except ImportError:
        raise MissingDependencyError("huggingface_hub", "publish") from None
    return huggingface_hub


# ----------------------------------------------------------------------------- inputs


def check_repo_id(repo_id: str) -> str:
    """``repo_id`` if it is a valid ``OWNER/NAME`` Hub repository id, else a ParameterError."""
    _import_hub()
    utils = importlib.import_module("huggingface_hub.utils")
    problem = None
    if repo_id.count("/") != 1:
        problem = "is not of the form OWNER/NAME"
    else:
        try:
            utils.validate_repo_id(repo_id)
        except ValueError as exc:  # HFValidationError
            problem = f"is not a valid Hub repository id ({str(exc).splitlines()[0]})"
    if problem:
        raise ParameterError(
            f"--repo-id '{repo_id}' {problem}",
            "give OWNER/NAME with letters, digits, '-', '_' and '.', e.g. my-org/my-dataset",
        )
    return repo_id


def find_token() -> str | None:
    """The Hugging Face token from the standard places (``HF_TOKEN``, the login file)."""
    hub = _import_hub()
    token = hub.get_token()
    return str(token) if token else None


def default_out(root: Path) -> Path:
    """The default staging folder: ``{dataset}-hub`` next to the dataset."""
    resolved = root.resolve()
    return resolved.parent / f"{resolved.name}-hub"


def _check_out(root: Path, out: Path) -> None:
    check_output_root(out)
    r, o = root.resolve(), out.resolve()
    if o == r or r in o.parents:
        raise OutputPathError(
            f"staging folder '{out}' is inside the dataset '{root}'",
            "choose a folder outside the dataset for --out",
        )
    if o in r.parents:
        raise OutputPathError(
            f"staging folder '{out}' contains the dataset '{root}'", "choose a new, empty folder"
        )
    if out.is_dir() and any(out.iterdir()):
        raise OutputPathError(
            f"staging folder '{out}' is not empty",
            "choose a new or empty folder for --out, or pass --resume to upload a folder "
            "staged before",
        )


def validation_summary(root: Path, progress: Progress | None = None) -> tuple[bool, int, list[str]]:
    """Run :func:`~bearing_data.validation.check_dataset`: whether it passed, how many problems
    it found, and the one-line messages of those it lists."""
    from bearing_data.validation import check_dataset

    report = check_dataset(root, progress=progress or NULL_PROGRESS)
    return report.ok, report.total, [f.message for f in report.findings]


# ----------------------------------------------------------------------------- the source


@dataclass(frozen=True)
class _Column:
    """A published column: name, kind (image, string, int64, float64, bool), description."""

    name: str
    kind: str
    description: str = ""


@dataclass
class _Source:
    """What staging reads from a dataset, loaded once."""

    root: Path
    manifest: dict[str, Any]
    meta: pd.DataFrame  # metadata.csv as text, published rows only
    hub_split: NDArray[np.object_]  # Hub split of each row of ``meta``
    label_columns: list[_Column]
    tiles: pd.DataFrame  # tiles.csv as text
    tile_ids: dict[str, str]  # tile path -> tile id
    views: dict[str, str]  # config -> query path column, views present
    has_split: bool
    excluded: int
    notes: list[str]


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


def _infer_kind(values: NDArray[np.str_]) -> str:
    filled = values[values != ""]
    for kind, dtype in (("int64", np.int64), ("float64", np.float64)):
        try:
            filled.astype(dtype)
        except ValueError:
            continue
        return kind
    return "string"


def _table_columns(df: pd.DataFrame, schema_name: str, skip: Iterable[str]) -> list[_Column]:
    known = _schema_kinds(schema_name)
    skipped = set(skip)
    cols: list[_Column] = []
    for name in df.columns:
        if name in skipped or name.endswith("_path"):
            continue
        kind, desc = known.get(name, (None, ""))
        cols.append(_Column(name, kind or _infer_kind(df[name].to_numpy(dtype=str)), desc))
    return cols


def _load_source(root: Path) -> _Source:
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "give the folder made by 'bearing-data build'",
        )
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
    has_split = "split" in meta.columns
    excluded = 0
    if has_split:
        raw = meta["split"].to_numpy(dtype=str)
        bad = sorted(set(raw) - {*_SPLIT_NAMES, _EXCLUDED})
        if bad:
            raise DatasetError(
                f"metadata.csv's split column has the value(s) {', '.join(map(repr, bad))}",
                "re-run bearing-data split (values: train, val, test, excluded)",
            )
        keep = raw != _EXCLUDED
        excluded = int((~keep).sum())
        meta = meta[keep].reset_index(drop=True)
        hub_split = np.array([_SPLIT_NAMES[s] for s in raw[keep]], dtype=object)
    else:
        hub_split = np.full(len(meta), "train", dtype=object)
        notes.append(
            "metadata.csv has no split column: every sample is published in one train split "
            "(run bearing-data split first for train / validation / test)"
        )
    if not len(meta):
        raise DatasetError("every sample of the dataset is excluded", "re-run bearing-data split")
    tiles = _read_text_table(root / layout.TILES_TABLE)
    if not {"tile_id", "path"} <= set(tiles.columns):
        raise DatasetError("tiles.csv lacks the tile_id or path column", "rebuild the dataset")
    tile_ids = dict(zip(tiles["path"], tiles["tile_id"], strict=True))
    views = {"satellite-view": "sat_path"}
    if "uav_path" in meta.columns and (meta["uav_path"] != "").any():
        views["uav-view"] = "uav_path"
    labels = _table_columns(meta, "metadata", skip=("split", "sample_id"))
    return _Source(
        root=root,
        manifest=manifest,
        meta=meta,
        hub_split=hub_split,
        label_columns=labels,
        tiles=tiles,
        tile_ids=tile_ids,
        views=views,
        has_split=has_split,
        excluded=excluded,
        notes=notes,
    )


def _tile_id(src: _Source, path: str) -> str:
    return src.tile_ids.get(path) or PurePosixPath(path).stem


# ----------------------------------------------------------------------------- arrow helpers


def _arrow_type(pa: ModuleType, kind: str) -> Any:
    if kind == "image":
        return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    return {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64()}.get(
        kind, pa.bool_()
    )


def _hf_feature(kind: str) -> dict[str, str]:
    if kind == "image":
        return {"_type": "Image"}
    return {"dtype": kind, "_type": "Value"}


def _arrow_schema(pa: ModuleType, columns: Sequence[_Column]) -> Any:
    features = {c.name: _hf_feature(c.kind) for c in columns}
    meta = {"huggingface": json.dumps({"info": {"features": features}}, separators=(",", ":"))}
    return pa.schema([(c.name, _arrow_type(pa, c.kind)) for c in columns], metadata=meta)


def _arrow_values(pa: ModuleType, col: str, values: NDArray[np.str_], kind: str) -> Any:
    """Text cells of one column as an Arrow array of ``kind`` (empty cells: null, or "").

    Numbers are parsed by Arrow's cast (correctly rounded: a float's shortest repr in the CSV
    gives back the same float).
    """
    if kind == "string":
        return pa.array(values, type=pa.string())
    blank = values == ""
    if kind == "bool":
        return pa.array(np.isin(np.char.lower(values), ["true", "1"]), mask=blank)
    import pyarrow.compute as pc

    text = pa.array(values, type=pa.string(), mask=blank if blank.any() else None)
    try:
        return pc.cast(text, pa.int64() if kind == "int64" else pa.float64())
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise DatasetError(
            f"column '{col}' has a value that is not "
            + ("an integer" if kind == "int64" else "a number"),
            "run bearing-data validate to find it",
        ) from None


def _binary_array(pa: ModuleType, chunks: Sequence[bytes], type_: Any) -> Any:
    """One Arrow binary (or UTF-8 string) array from byte strings, copied once."""
    lengths = np.fromiter((len(c) for c in chunks), dtype=np.int64, count=len(chunks))
    if lengths.sum() >= 2**31:
        return pa.array(list(chunks), type=type_)
    offsets = np.zeros(len(chunks) + 1, dtype=np.int32)
    offsets[1:] = np.cumsum(lengths)
    data = pa.py_buffer(b"".join(chunks))
    array = pa.Array.from_buffers(type_, len(chunks), [None, pa.py_buffer(offsets), data])
    if type_ == pa.string():
        try:
            array.validate(full=True)
        except pa.ArrowInvalid:
            raise DatasetError(
                "a per-sample JSON file is not valid UTF-8", "run bearing-data validate"
            ) from None
    return array


def _image_array(pa: ModuleType, data: Sequence[bytes], paths: Sequence[str]) -> Any:
    return pa.StructArray.from_arrays(
        [_binary_array(pa, data, pa.binary()), pa.array(list(paths), type=pa.string())],
        names=["bytes", "path"],
    )


def _writer_options(pa: ModuleType, columns: Sequence[_Column]) -> dict[str, Any]:
    plain = [c.name for c in columns if c.kind != "image"]
    options: dict[str, Any] = {
        "compression": "snappy",
        "use_dictionary": [  # repeated values only; ids and JSON documents are unique
            c.name for c in columns if c.kind == "string" and c.name not in _UNIQUE_COLUMNS
        ],
        "write_statistics": plain,
        "write_page_index": True,
    }
    if int(pa.__version__.split(".")[0]) >= 21:
        options["use_content_defined_chunking"] = True  # Xet deduplicates re-uploads
    return options


def _prefetch(fn: Callable[[T], R], items: Iterable[T], pool: ThreadPoolExecutor) -> Iterator[R]:
    """``map(fn, items)`` with up to ``_PREFETCH`` items computed ahead on ``pool``."""
    pending: deque[Future[R]] = deque()
    for item in items:
        pending.append(pool.submit(fn, item))
        if len(pending) > _PREFETCH:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


def _read(root: Path, rel: str) -> bytes:
    try:
        return (root / safe_relpath(rel)).read_bytes()
    except OSError as exc:
        raise DatasetError(
            f"cannot read '{rel}' of the dataset ({exc.strerror or exc})",
            "run bearing-data validate to find missing files",
        ) from None


# ----------------------------------------------------------------------------- parquet


@dataclass(frozen=True)
class Part:
    """One config/split as staged: its rows and files (POSIX paths in the staged folder)."""

    config: str
    split: str
    rows: int
    files: tuple[str, ...]
    nbytes: int = 0  # Arrow size of the rows (the card's num_bytes)


@dataclass(frozen=True)
class _Table:
    """Rows to write: typed columns, and per row the files of each image column."""

    columns: list[_Column]
    values: dict[str, Any]  # column name -> Arrow array (non-image columns)
    images: dict[str, list[str]]  # image column -> dataset-relative path per row
    json_paths: list[str] | None  # per row: the JSON whose text is ``sample_json``

    @property
    def rows(self) -> int:
        first = next(iter(self.images.values()))
        return len(first)

    def slice(self, start: int, stop: int) -> _Table:
        """Rows ``[start, stop)`` with compact copies of the Arrow arrays: a work unit then
        pickles only its own rows, and sees the same arrays inline as in a worker process."""
        pa, _ = _import_pyarrow()
        return _Table(
            self.columns,
            {k: pa.concat_arrays([v.slice(start, stop - start)]) for k, v in self.values.items()},
            {k: v[start:stop] for k, v in self.images.items()},
            None if self.json_paths is None else self.json_paths[start:stop],
        )


def _footer_bytes(n_columns: int, groups: int) -> int:
    """Bytes reserved for a shard's footer and page index after the data: measured at about
    14 kB per group of 100 rows for the 33 columns of a satellite-view shard; with room."""
    return 8192 + groups * n_columns * 640


#: A Parquet file starts with these 4 bytes before its first row group.
_MAGIC_BYTES = 4


class _ShardWriter:
    """Writes row groups into stage files ``{prefix}-{k:03d}.partial`` of at most
    ``max_bytes`` each (a file holds at least one row group); the caller names them.

    Files are opened without creating folders: a stage removed after a failure elsewhere is
    not brought back by a worker that is still running.
    """

    def __init__(
        self, stage: Path, prefix: str, schema: Any, options: dict[str, Any], max_bytes: int
    ) -> None:
        self.pa, self.pq = _import_pyarrow()
        self.stage, self.prefix, self.schema = stage, prefix, schema
        self.options, self.max_bytes = options, max_bytes
        self.parts: list[str] = []
        self.sink: Any = None
        self.writer: Any = None
        self.groups = 0

    def write(self, table: Any, estimate: int) -> None:
        if self.writer is not None:
            size = self.sink.tell() + estimate + _footer_bytes(len(self.schema), self.groups + 1)
            if size > self.max_bytes:
                self._close()
        if self.writer is None:
            rel = f"{self.prefix}-{len(self.parts):03d}.partial"
            self.parts.append(rel)
            self.sink = self.pa.OSFile(str(self.stage / rel), "wb")
            self.writer = self.pq.ParquetWriter(self.sink, self.schema, **self.options)
            self.groups = 0
        self.writer.write_table(table, row_group_size=max(table.num_rows, 1))
        self.groups += 1

    def _close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.sink.close()
            self.writer = self.sink = None

    def finish(self) -> list[str]:
        """Close the last file; the stage-relative temporary names, in order."""
        self._close()
        return list(self.parts)

    def abort(self) -> None:
        with suppress(Exception):
            self._close()
        for rel in self.parts:
            with suppress(OSError):
                (self.stage / rel).unlink()


@dataclass(frozen=True)
class _ShardTask:
    """One work unit: one planned shard of a config/split. It carries its rows (values and
    file paths) and writes into the stage by itself, under temporary names the parent then
    gives their ``-{i:05d}-of-{n:05d}`` names (picklable: paths are absolute)."""

    root: Path  # the dataset
    stage: Path  # the stage folder; data/{config} exists in it
    prefix: str  # stage-relative temporary name stem: data/{config}/{split}-{index:05d}
    table: _Table  # the shard's rows only
    max_bytes: int
    rows_per_group: int


@dataclass(frozen=True)
class _ShardResult:
    """What a shard unit wrote: its files (temporary names; one unless the estimate the plan
    used fell short) and the Arrow size of its image and JSON columns."""

    files: tuple[FileRecord, ...]
    nbytes: int


def _write_shard(task: _ShardTask) -> _ShardResult:
    """Read a shard's images and JSON documents and write its row groups (a work unit: run
    inline or in a worker process; the bytes depend only on the task)."""
    pa, _ = _import_pyarrow()
    table, root, rows_per_group = task.table, task.root, task.rows_per_group
    schema = _arrow_schema(pa, table.columns)
    writer = _ShardWriter(
        task.stage, task.prefix, schema, _writer_options(pa, table.columns), task.max_bytes
    )
    n = table.rows
    image_cols = [c.name for c in table.columns if c.kind == "image"]
    cache: dict[str, bytes] = {}

    def read_group(start: int) -> tuple[int, dict[str, list[bytes]], list[bytes]]:
        stop = min(start + rows_per_group, n)
        data: dict[str, list[bytes]] = {}
        for name in image_cols:
            paths = table.images[name][start:stop]
            if name == "image":
                data[name] = [_read(root, p) for p in paths]
            else:  # tiles: few distinct files, read once
                data[name] = [
                    cache[p] if p in cache else cache.setdefault(p, _read(root, p)) for p in paths
                ]
        texts = (
            [_read(root, p).rstrip(b"\n") for p in table.json_paths[start:stop]]
            if table.json_paths is not None
            else []
        )
        return start, data, texts

    nbytes = 0
    try:
        with ThreadPoolExecutor(_READ_THREADS, thread_name_prefix="publish-read") as pool:
            for start, data, texts in _prefetch(read_group, range(0, n, rows_per_group), pool):
                stop = min(start + rows_per_group, n)
                arrays = []
                estimate = 0
                for col in table.columns:
                    if col.kind == "image":
                        estimate += sum(len(b) for b in data[col.name])
                        array = _image_array(pa, data[col.name], table.images[col.name][start:stop])
                        nbytes += array.nbytes
                    elif col.name == "sample_json":
                        estimate += sum(len(t) for t in texts)
                        array = _binary_array(pa, texts, pa.string())
                        nbytes += array.nbytes
                    else:
                        array = table.values[col.name].slice(start, stop - start)
                    arrays.append(array)
                estimate += (stop - start) * 8 * len(table.columns)
                writer.write(pa.Table.from_arrays(arrays, schema=schema), estimate)
        written = writer.finish()
    except BaseException:
        writer.abort()
        raise
    records = tuple(
        FileRecord(rel, (task.stage / rel).stat().st_size, hash_file(task.stage / rel))
        for rel in written
    )
    return _ShardResult(records, nbytes)


def _file_size(root: Path, rel: str) -> int:
    """Size of a dataset file, from ``stat`` (a missing one fails here, before any write)."""
    relkey(rel)  # refuses a path that escapes the dataset (string operations only)
    try:
        return os.stat(os.path.join(root, rel)).st_size
    except OSError as exc:
        raise DatasetError(
            f"cannot read '{rel}' of the dataset ({exc.strerror or exc})",
            "run bearing-data validate to find missing files",
        ) from None


def _plan_shards(
    root: Path, table: _Table, max_bytes: int, rows_per_group: int, sizes: dict[str, int]
) -> list[tuple[int, int]]:
    """The row ranges of a config/split's shards, decided before any is written, so that each
    shard is a work unit and the files are the same for any number of workers.

    The rule is the writer's: a row group joins the shard while the shard's bytes, the
    group's estimate (its files' sizes, known from ``stat`` without reading them, plus 8 bytes
    per cell) and the footer reserve stay within ``max_bytes``; here the shard's bytes are the
    estimates of its groups too. The estimate is above what the compressed rows take (JSON
    text compresses), so a planned shard stays within the limit. ``sizes`` caches file sizes.
    """
    n = table.rows
    if n == 0:
        return []

    def size(rel: str) -> int:
        if rel not in sizes:
            sizes[rel] = _file_size(root, rel)
        return sizes[rel]

    per_row = np.zeros(n, dtype=np.int64)
    for col in table.columns:
        if col.kind == "image":
            per_row += np.fromiter(map(size, table.images[col.name]), np.int64, count=n)
    if table.json_paths is not None:
        per_row += np.fromiter(map(size, table.json_paths), np.int64, count=n)
    starts = np.arange(0, n, rows_per_group)
    lengths = np.diff(np.append(starts, n))
    estimates = np.add.reduceat(per_row, starts) + lengths * 8 * len(table.columns)
    ranges: list[tuple[int, int]] = []
    first, written, groups = 0, _MAGIC_BYTES, 0
    for g, estimate in enumerate(estimates.tolist()):
        reserve = _footer_bytes(len(table.columns), groups + 1)
        if groups and written + estimate + reserve > max_bytes:
            ranges.append((first, g))
            first, written, groups = g, _MAGIC_BYTES, 0
        written += estimate
        groups += 1
    ranges.append((first, len(estimates)))
    return [(int(starts[a]), int(starts[b]) if b < len(starts) else n) for a, b in ranges]


def _values_nbytes(table: _Table, rows_per_group: int) -> int:
    """Arrow size of the columns read from the tables (not images, not JSON), summed over
    the row groups as sliced from the whole split (the card's num_bytes, as before)."""
    names = [c.name for c in table.columns if c.kind != "image" and c.name != "sample_json"]
    total = 0
    for start in range(0, table.rows, rows_per_group):
        length = min(rows_per_group, table.rows - start)
        total += sum(table.values[name].slice(start, length).nbytes for name in names)
    return int(total)


def _map_units(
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


def _sample_table(src: _Source, rows: NDArray[np.intp], query_col: str, tiles: str) -> _Table:
    pa, _ = _import_pyarrow()
    meta = src.meta.iloc[rows]
    what = "the rendered UAV view" if query_col == "uav_path" else "the satellite-view patch"
    cols: list[_Column] = [
        _Column("sample_id", "string", "Sample id: {city}_b{XX}_{YY}_s{NNN}."),
        _Column("image", "image", f"Query image: {what} (from {query_col})."),
    ]
    values: dict[str, Any] = {}
    images: dict[str, list[str]] = {"image": meta[query_col].tolist()}
    for slot in TILE_SLOTS:
        paths = meta[f"{slot}_path"].tolist()
        if tiles == "embed":
            cols.append(_Column(slot, "image", f"Tile {slot} of the block (see p_slot_order)."))
            images[slot] = paths
        else:
            name = f"{slot}_tile"
            cols.append(
                _Column(name, "string", f"Tile id of slot {slot}: a row of the tiles config.")
            )
            values[name] = pa.array([_tile_id(src, p) for p in paths], type=pa.string())
    values["sample_id"] = pa.array(meta["sample_id"].tolist(), type=pa.string())
    for col in src.label_columns:
        cols.append(col)
        values[col.name] = _arrow_values(pa, col.name, meta[col.name].to_numpy(dtype=str), col.kind)
    cols.append(_Column("sample_json", "string", "The per-sample JSON document, verbatim."))
    return _Table(cols, values, images, meta["json_path"].tolist())


def _tile_table(src: _Source) -> _Table:
    pa, _ = _import_pyarrow()
    tiles = src.tiles
    used: dict[str, set[str]] = {}
    for slot in TILE_SLOTS:
        for path, split in zip(src.meta[f"{slot}_path"], src.hub_split, strict=True):
            used.setdefault(path, set()).add(str(split))
    labels = _table_columns(tiles, "tiles", skip=("tile_id", "path"))
    cols = [
        _Column("tile_id", "string", "Tile id: {city}_r{RR}_c{CC}."),
        _Column("image", "image", "The tile image."),
        *labels,
        _Column(
            "used_by",
            "string",
            "Published splits with a sample using this tile (comma-separated; empty: none).",
        ),
    ]
    values: dict[str, Any] = {"tile_id": pa.array(tiles["tile_id"].tolist(), type=pa.string())}
    for col in labels:
        values[col.name] = _arrow_values(
            pa, col.name, tiles[col.name].to_numpy(dtype=str), col.kind
        )
    order = {s: i for i, s in enumerate(HUB_SPLITS)}
    values["used_by"] = pa.array(
        [",".join(sorted(used.get(p, ()), key=order.__getitem__)) for p in tiles["path"]],
        type=pa.string(),
    )
    return _Table(cols, values, {"image": tiles["path"].tolist()}, None)


def _split_rows(src: _Source, query_col: str) -> dict[str, NDArray[np.intp]]:
    has_query = src.meta[query_col].to_numpy(dtype=str) != ""
    out: dict[str, NDArray[np.intp]] = {}
    for split in HUB_SPLITS:
        rows = np.flatnonzero((src.hub_split == split) & has_query)
        if len(rows):
            out[split] = rows
    return out


def _stage_parquet(
    stage: Stage,
    src: _Source,
    ex: Executor,
    *,
    tiles: str,
    max_bytes: int,
    rows_per_group: int,
    progress: Progress,
) -> tuple[list[Part], dict[str, list[_Column]]]:
    """Plan every config/split's shards, write them as work units on ``ex``, then name them;
    the parts written and each config's columns."""
    tables: list[tuple[str, str, _Table]] = [
        (config, split, _sample_table(src, rows, query_col, tiles))
        for config, query_col in src.views.items()
        for split, rows in _split_rows(src, query_col).items()
    ]
    if tiles == "table":
        tables.append((TILES_CONFIG, "train", _tile_table(src)))
    columns: dict[str, list[_Column]] = {}
    stage_path, root = stage.path.resolve(), src.root.resolve()
    sizes: dict[str, int] = {}
    tasks: list[_ShardTask] = []
    owner: list[int] = []  # task -> index in ``tables``
    for k, (config, split, table) in enumerate(tables):
        columns.setdefault(config, table.columns)
        plan = _plan_shards(src.root, table, max_bytes, rows_per_group, sizes)
        if plan:  # the workers create no folder (see _ShardWriter)
            (stage_path / "data" / config).mkdir(parents=True, exist_ok=True)
        for i, (start, stop) in enumerate(plan):
            prefix = f"data/{config}/{split}-{i:05d}"
            task = _ShardTask(
                root, stage_path, prefix, table.slice(start, stop), max_bytes, rows_per_group
            )
            tasks.append(task)
            owner.append(k)
    rows = [t.table.rows for t in tasks]
    progress.start("parquet shards", sum(rows))

    def done(i: int, _result: _ShardResult) -> None:
        progress.advance(rows[i])

    results = _map_units(ex, _write_shard, tasks, done)
    parts: list[Part] = []
    for k, (config, split, table) in enumerate(tables):
        mine = [r for r, o in zip(results, owner, strict=True) if o == k]
        written = [rec for r in mine for rec in r.files]
        records = []
        for i, rec in enumerate(written):
            final = f"data/{config}/{split}-{i:05d}-of-{len(written):05d}.parquet"
            os.replace(stage.path / rec.path, stage.path / final)
            records.append(FileRecord(final, rec.size, rec.sha256))
        stage.add_records(records)
        nbytes = _values_nbytes(table, rows_per_group) + sum(r.nbytes for r in mine)
        parts.append(Part(config, split, table.rows, tuple(r.path for r in records), nbytes))
    return parts, columns


# ----------------------------------------------------------------------------- imagefolder


@dataclass(frozen=True)
class _FolderTask:
    """One work unit of the imagefolder format: one config/split's folder (its images and
    its metadata.csv), written into the stage by itself (picklable: paths are absolute)."""

    root: Path  # the dataset
    stage: Path  # the stage folder
    folder: str  # {config}/{split}
    files: tuple[str, ...]  # dataset-relative images to copy, in order of first use
    table: pd.DataFrame  # metadata.csv without its last column, sample_json
    json_paths: tuple[str, ...]


def _put(stage: Path, rel: str, data: bytes, made: set[str]) -> FileRecord:
    """Write a stage file (temporary name, then renamed), making its folders below the stage
    but never the stage itself: a stage removed after a failure stays removed."""
    key = relkey(rel)
    folder = key.rpartition("/")[0]
    if folder and folder not in made:
        p = stage
        for name in folder.split("/"):
            p = p / name
            with suppress(FileExistsError):
                p.mkdir()
        made.add(folder)
    target = stage / key
    write_atomic(target, data)
    return FileRecord(key, len(data), hashlib.sha256(data).hexdigest())


def _write_folder(task: _FolderTask) -> tuple[FileRecord, ...]:
    """Copy a split's images and write its metadata.csv (a work unit)."""
    made: set[str] = set()
    records = [
        _put(task.stage, f"{task.folder}/{safe_relpath(rel)}", _read(task.root, rel), made)
        for rel in task.files
    ]
    table = task.table.copy()
    table["sample_json"] = [
        _read(task.root, p).decode("utf-8").rstrip("\n") for p in task.json_paths
    ]
    text = table.to_csv(index=False, lineterminator="\n")
    records.append(_put(task.stage, f"{task.folder}/metadata.csv", text.encode("utf-8"), made))
    return tuple(records)


def _stage_imagefolder(
    stage: Stage, src: _Source, ex: Executor, progress: Progress
) -> tuple[list[Part], list[str]]:
    """Copy the images of every config/split and write their metadata.csv files, one work
    unit per config/split on ``ex``."""
    plan: list[tuple[str, str, pd.DataFrame, str]] = []
    files = 0
    for config, query_col in src.views.items():
        for split, rows in _split_rows(src, query_col).items():
            meta = src.meta.iloc[rows]
            distinct = set(meta[query_col])
            for slot in TILE_SLOTS:
                distinct.update(meta[f"{slot}_path"])
            files += len(distinct) + 1
            plan.append((config, split, meta, query_col))
    if files > MAX_IMAGEFOLDER_FILES:
        raise ParameterError(
            f"--format imagefolder would stage {files:,} files (more than "
            f"{MAX_IMAGEFOLDER_FILES:,}; the Hub allows 100,000 per repository)",
            "use --format parquet, which packs the images into a few Parquet shards",
        )
    label_names = [c.name for c in src.label_columns]
    dropped = sorted(
        {name for _, _, meta, _ in plan for name in label_names if (meta[name] == "").all()}
    )
    stage_path, root = stage.path.resolve(), src.root.resolve()
    tasks: list[_FolderTask] = []
    for config, split, meta, query_col in plan:
        copies = dict.fromkeys(
            [*meta[query_col], *(p for s in TILE_SLOTS for p in meta[f"{s}_path"])]
        )
        for rel in copies:
            _file_size(src.root, rel)  # a missing file fails here, before any is written
        table = pd.DataFrame({"file_name": meta[query_col].to_numpy()})
        for slot in TILE_SLOTS:
            table[f"{slot}_file_name"] = meta[f"{slot}_path"].to_numpy()
        table["sample_id"] = meta["sample_id"].to_numpy()
        for slot in TILE_SLOTS:
            table[f"{slot}_tile"] = [_tile_id(src, p) for p in meta[f"{slot}_path"]]
        for name in label_names:
            if name not in dropped:
                table[name] = meta[name].to_numpy()
        json_paths = tuple(meta["json_path"])
        tasks.append(
            _FolderTask(root, stage_path, f"{config}/{split}", tuple(copies), table, json_paths)
        )
    progress.start("imagefolder", sum(len(t.table) for t in tasks))

    def done(i: int, records: tuple[FileRecord, ...]) -> None:
        stage.add_records(records)
        progress.advance(len(tasks[i].table))

    _map_units(ex, _write_folder, tasks, done)
    parts: list[Part] = []
    for (config, split, meta, _), task in zip(plan, tasks, strict=True):
        listed = sorted(f"{task.folder}/{safe_relpath(r)}" for r in task.files)
        parts.append(Part(config, split, len(meta), (f"{task.folder}/metadata.csv", *listed)))
    return parts, dropped


# ----------------------------------------------------------------------------- the card


_SIZE_NAMES = ("1K", "10K", "100K", "1M", "10M", "100M", "1B", "10B", "100B", "1T")


def size_category(n: int) -> str:
    """The Hub's ``size_categories`` value for ``n`` rows (n<1K, 1K<n<10K, ..., n>1T)."""
    for k, name in enumerate(_SIZE_NAMES):
        if n < 10 ** (k + 3):
            return "n<1K" if k == 0 else f"{_SIZE_NAMES[k - 1]}<n<{name}"
    return "n>1T"


def _yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def _sanitized_recipe(recipe: Mapping[str, Any]) -> dict[str, Any]:
    """The manifest's recipe with local file paths reduced to file names."""
    out = json.loads(json.dumps(recipe))
    for city in out.get("cities", []):
        for key in ("image", "dsm"):
            if isinstance(city.get(key), str):
                city[key] = PurePosixPath(city[key].replace("\\", "/")).name
    return dict(out)


def _pct(share: Any) -> str:
    return "-" if not isinstance(share, int | float) else f"{100 * share:.1f}%"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _leakage(src: _Source) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    section = src.manifest.get("split")
    leak = section.get("leakage") if isinstance(section, dict) else None
    path = src.root / "splits" / "leakage.json"
    if leak is None and path.is_file():
        try:
            leak = json.loads(path.read_text()).get("leakage")
        except (OSError, ValueError):
            leak = None
    return (section if isinstance(section, dict) else None), (
        leak if isinstance(leak, dict) else None
    )


@dataclass(frozen=True)
class _CardInput:
    repo_id: str
    license: str
    pretty_name: str
    fmt: str
    tiles: str
    parts: list[Part]
    columns: dict[str, list[_Column]]
    validation: tuple[bool, int, bool]  # passed, problems, forced
    dropped: list[str]
    sizes: dict[str, int]  # staged file -> bytes
    rows_per_group: int = ROWS_PER_GROUP


def _front_matter(src: _Source, card: _CardInput) -> dict[str, Any]:
    samples = sum(p.rows for p in card.parts if p.config == "satellite-view")
    configs: list[dict[str, Any]] = []
    infos: list[dict[str, Any]] = []
    for config in [
        *src.views,
        *([TILES_CONFIG] if card.fmt == "parquet" and card.tiles == "table" else []),
    ]:
        parts = [p for p in card.parts if p.config == config]
        if not parts:
            continue
        pattern = "data/{c}/{s}-*.parquet" if card.fmt == "parquet" else "{c}/{s}/**"
        entry: dict[str, Any] = {"config_name": config}
        if config == "satellite-view":
            entry["default"] = True
        entry["data_files"] = [
            {"split": p.split, "path": pattern.format(c=config, s=p.split)} for p in parts
        ]
        configs.append(entry)
        if card.fmt == "parquet":
            infos.append(
                {
                    "config_name": config,
                    "features": [
                        {"name": c.name, "dtype": "image" if c.kind == "image" else c.kind}
                        for c in card.columns[config]
                    ],
                    "splits": [
                        {"name": p.split, "num_bytes": p.nbytes, "num_examples": p.rows}
                        for p in parts
                    ],
                    "download_size": sum(card.sizes.get(f, 0) for p in parts for f in p.files),
                    "dataset_size": sum(p.nbytes for p in parts),
                }
            )
    front: dict[str, Any] = {
        "license": card.license,
        "pretty_name": card.pretty_name,
        "task_categories": ["image-feature-extraction"],
        "tags": [
            "uav",
            "cross-view",
            "geo-localization",
            "visual-localization",
            "remote-sensing",
            "satellite-imagery",
            "bearing-data",
        ],
        "size_categories": [size_category(samples)],
        "configs": configs,
    }
    if infos:
        front["dataset_info"] = infos
    return front


def _counts_table(src: _Source, card: _CardInput) -> str:
    meta_city = src.meta["city_id"].to_numpy(dtype=str)
    cities = sorted(set(meta_city))
    splits = [s for s in HUB_SPLITS if (src.hub_split == s).any()]
    rows = []
    for city in cities:
        in_city = meta_city == city
        rows.append(
            [
                f"`{city}`",
                *(f"{int((in_city & (src.hub_split == s)).sum()):,}" for s in splits),
                f"{int(in_city.sum()):,}",
            ]
        )
    rows.append(
        ["**all**", *(f"{int((src.hub_split == s).sum()):,}" for s in splits), f"{len(src.meta):,}"]
    )
    return _md_table(["city", *splits, "total"], rows)


def _load_snippet(card: _CardInput, src: _Source) -> str:
    repo = card.repo_id
    if card.fmt == "imagefolder":
        return "\n".join(
            [
                "```python",
                "from datasets import load_dataset",
                "",
                f'ds = load_dataset("{repo}", "satellite-view")  # splits: '
                + ", ".join(p.split for p in card.parts if p.config == "satellite-view"),
                'row = ds["train"][0]'
                if any(p.split == "train" for p in card.parts)
                else "row = next(iter(ds.values()))[0]",
                'query, p1 = row["image"], row["p1"]  # PIL images; p2, p3, p4 likewise',
                "```",
            ]
        )
    first = next(p.split for p in card.parts if p.config == "satellite-view")
    lines = [
        "```python",
        "from datasets import load_dataset",
        "",
        f'ds = load_dataset("{repo}", "satellite-view")'
        + ('  # or "uav-view"' if "uav-view" in src.views else ""),
        f'row = ds["{first}"][0]',
        'query = row["image"]  # a PIL image',
    ]
    if card.tiles == "table":
        lines += [
            f'tiles = load_dataset("{repo}", "{TILES_CONFIG}", split="train")',
            'tile_image = dict(zip(tiles["tile_id"], tiles["image"]))  # every tile, decoded once',
            'p1, p2, p3, p4 = (tile_image[row[f"p{i}_tile"]] for i in range(1, 5))',
        ]
    else:
        lines += ['p1, p2, p3, p4 = (row[f"p{i}"] for i in range(1, 5))']
    lines += [
        'x, y, cos_a, sin_a = row["x_norm"], row["y_norm"], row["x_cosa"], row["y_sina"]',
        "```",
    ]
    return "\n".join(lines)


def _card_text(src: _Source, card: _CardInput) -> str:
    m = src.manifest
    recipe = m.get("recipe", {}) if isinstance(m.get("recipe"), dict) else {}
    body: list[str] = [f"# {card.pretty_name}", ""]
    desc = recipe.get("description")
    body += [
        "A UAV-to-satellite cross-view dataset for vision-only UAV localization and navigation, "
        "in the layout of **Bearing-UAV-90K** (Liu et al., *Beyond Matching to Tiles: Bridging "
        "Unaligned Aerial and Satellite Views for Vision-Only UAV Navigation*, CVPR 2026). "
        f"Built and published with bearing-data {m.get('package_version', __version__)}"
        + (f": {desc}" if isinstance(desc, str) and desc else "."),
        "",
        "## Licence",
        "",
        f"The card declares `license: {card.license}`"
        + (" (the default: no permission is implied)." if card.license == DEFAULT_LICENSE else "."),
        "**The satellite and aerial imagery keeps the licence of its source**: whoever publishes "
        "this dataset is responsible for having the right to redistribute every city image it "
        "was built from. Synthetic cities (see the recipe) are generated by bearing-data.",
        "",
        "## Configurations and splits",
        "",
    ]
    part_rows = [[f"`{p.config}`", p.split, f"{p.rows:,}", len(p.files)] for p in card.parts]
    body += [_md_table(["config", "split", "rows", "files"], part_rows), ""]
    if card.fmt == "parquet":
        body += [
            "Each sample config has one row per sample: `sample_id`, the query `image`, the four "
            "tiles of its block, every label column of the source `metadata.csv` and the "
            "per-sample JSON document verbatim (`sample_json`). "
            + (
                f"Tiles are stored once, in the `{TILES_CONFIG}` config (one row per tile, a "
                "single split named `train` by the Hub's convention; `used_by` lists the sample "
                "splits whose samples use the tile), and referenced by id in `p1_tile` .. "
                "`p4_tile`: embedding them in every row would make the dataset about five times "
                "larger."
                if card.tiles == "table"
                else "The four tiles are embedded in every row as the image columns `p1` .. `p4`."
            ),
            f"Images are `{{bytes, path}}` structs (the Hub's Image feature; `path` is the file's "
            "path in the source dataset). Parquet shards hold row groups of "
            f"{card.rows_per_group} rows.",
            "",
        ]
    else:
        body += [
            "ImageFolder layout: `{config}/{split}/metadata.csv` lists the samples of a split; "
            "`file_name` is the query image and `p1_file_name` .. `p4_file_name` the four tiles "
            "(loaded as the image columns `image`, `p1` .. `p4`). The tiles a split uses are "
            "copied into its folder.",
            "",
        ]
        if card.dropped:
            body += [
                "Columns left out of this format because they are empty in a split (ImageFolder "
                "infers column types per split): "
                + ", ".join(f"`{c}`" for c in card.dropped)
                + ". The Parquet format keeps them.",
                "",
            ]
    if "uav-view" in src.views:
        no_uav = int((src.meta["uav_path"] == "").sum())
        body += [
            "`uav-view` uses the rendered UAV view (`uav_path`) as the query image"
            + (f"; {no_uav:,} samples without one are only in `satellite-view`." if no_uav else ".")
            + " The labels are those of the same pose.",
            "",
        ]
    if "weather_path" in src.meta.columns and (src.meta["weather_path"] != "").any():
        body += [
            "Weather-augmented query images (`weather_path`) are not published; their labels "
            "(`weather`, `weather_params`) are.",
            "",
        ]
    body += ["## Loading", "", _load_snippet(card, src), ""]
    body += ["## Samples per split and city", "", _counts_table(src, card), ""]
    for note in src.notes:
        body += [f"Note: {note}.", ""]
    if src.excluded:
        body += [
            f"{src.excluded:,} samples marked `excluded` (a buffer between spatially disjoint "
            "splits) are not published.",
            "",
        ]
    body += ["## Columns", ""]
    for config, cols in card.columns.items():
        body += [f"`{config}`:", ""]
        body += [
            _md_table(
                ["column", "type", "description"],
                [[f"`{c.name}`", c.kind, c.description or "-"] for c in cols],
            ),
            "",
        ]
    body += ["## Splits and leakage", ""]
    section, leak = _leakage(src)
    if section is not None:
        bits = [f"strategy `{section.get('strategy')}`", f"seed {section.get('seed')}"]
        if section.get("ratios") is not None:
            bits.append("ratios " + ", ".join(str(r) for r in section["ratios"]))
        for key in ("cell", "buffer", "test_city", "val_city"):
            if section.get(key) is not None:
                bits.append(f"{key.replace('_', ' ')} {section[key]}")
        body += ["Made by `bearing-data split`: " + ", ".join(bits) + ".", ""]
    elif src.has_split:
        body += ["The split column was not written by `bearing-data split` (no record of it).", ""]
    if leak:
        body += [
            "Leakage between splits: the share of the first split's samples whose rotated "
            "patch footprint overlaps a footprint of the second split (same city), and the share "
            "using a tile of the second split's blocks.",
            "",
            _md_table(
                ["pair", "samples", "footprint overlap", "shared tile"],
                [
                    [
                        k.replace("_vs_", " vs ").replace("val", "validation"),
                        f"{v.get('samples', 0):,}",
                        _pct(v.get("footprint_overlap_share")),
                        _pct(v.get("shared_tile_share")),
                    ]
                    for k, v in leak.items()
                    if isinstance(v, dict)
                ],
            ),
            "",
        ]
    elif src.has_split:
        body += ["No leakage report was recorded.", ""]
    else:
        body += ["No split: see the note above.", ""]
    recipe_yaml = yaml.safe_dump(
        _sanitized_recipe(recipe), sort_keys=False, allow_unicode=True, default_flow_style=None
    )
    body += ["## Recipe", "", "```yaml", recipe_yaml.rstrip(), "```", ""]
    seeds = m.get("seeds", {})
    if isinstance(seeds, dict) and seeds.get("block_seed"):
        body += [f"Per-block seeds: {seeds['block_seed']}.", ""]
    body += ["## Conventions", ""]
    conventions = m.get("conventions", {})
    if isinstance(conventions, dict):
        body += [
            f"- **{k}**: {v if isinstance(v, str) else json.dumps(v)}"
            for k, v in conventions.items()
        ]
    passed, problems, forced = card.validation
    body += ["", "## Validation", ""]
    if passed:
        body += ["`bearing-data validate` found no problem in the source dataset."]
    else:
        body += [
            f"`bearing-data validate` found {problems:,} problem(s) in the source dataset; "
            "it was published anyway (`--force`)."
            if forced
            else f"{problems:,} problem(s)."
        ]
    return "---\n" + _yaml(_front_matter(src, card)) + "---\n\n" + "\n".join(body) + "\n"


# ----------------------------------------------------------------------------- staging


@dataclass
class PublishReport:
    """What :func:`publish` (or :func:`stage_hub_folder`) did."""

    root: Path
    out: Path
    repo_id: str
    fmt: str
    tiles: str
    parts: list[Part] = field(default_factory=list)
    files: dict[str, int] = field(default_factory=dict)  # staged path -> bytes (to upload)
    rows: int = 0  # sample rows written, over all views
    notes: list[str] = field(default_factory=list)
    validation: tuple[bool, int] | None = None
    seconds: float = 0.0
    uploaded: bool = False
    url: str | None = None

    @property
    def file_count(self) -> int:
        return len(self.files)

    @property
    def total_bytes(self) -> int:
        return sum(self.files.values())


def _listing(out: Path) -> dict[str, int]:
    files: dict[str, int] = {}
    for dirpath, dirnames, filenames in os.walk(out):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for name in filenames:
            if name.startswith(".bearing-"):  # the stage's own lock file
                continue
            p = Path(dirpath) / name
            rel = p.relative_to(out).as_posix()
            if rel != STAGING_MARKER:
                files[rel] = p.stat().st_size
    return dict(sorted(files.items()))


def _check_options(
    fmt: str, tiles: str, license: str, max_shard_mb: float, rows_per_group: int
) -> None:
    if fmt not in FORMATS:
        raise ParameterError(f"--format '{fmt}' is unknown", f"choose {' or '.join(FORMATS)}")
    if tiles not in TILE_MODES:
        raise ParameterError(f"--tiles '{tiles}' is unknown", f"choose {' or '.join(TILE_MODES)}")
    if fmt == "imagefolder" and tiles != "table":
        raise ParameterError(
            "--tiles applies to --format parquet only",
            "drop --tiles (imagefolder has the tile files as image columns)",
        )
    if not _LICENSE_RE.match(license):
        raise ParameterError(
            f"--license '{license}' is not a Hub licence identifier",
            "give a lower-case id such as cc-by-4.0, cc-by-nc-4.0, mit or other",
        )
    if not math.isfinite(max_shard_mb) or max_shard_mb <= 0:
        raise ParameterError(f"--max-shard-mb is {max_shard_mb}", "give a positive size in MB")
    if rows_per_group < 1:
        raise ParameterError(f"rows per group is {rows_per_group}", "give at least 1")


def stage_hub_folder(
    root: Path,
    out: Path,
    *,
    repo_id: str,
    fmt: str = "parquet",
    tiles: str = "table",
    license: str = DEFAULT_LICENSE,
    pretty_name: str | None = None,
    max_shard_mb: float = DEFAULT_MAX_SHARD_MB,
    rows_per_group: int = ROWS_PER_GROUP,
    validation: tuple[bool, int, bool] = (True, 0, False),
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
) -> PublishReport:
    """Write the Hub-ready folder for ``root`` into ``out`` (new or empty), all at once.

    ``validation`` (passed, problems, forced) is only reported in the card. Shards (and
    imagefolder splits) are work units run by ``scheduler`` (default: in this process); the
    staged bytes do not depend on it.
    """
    _check_options(fmt, tiles, license, max_shard_mb, rows_per_group)
    _import_pyarrow()
    progress = progress or NULL_PROGRESS
    src = _load_source(root)
    _check_out(root, out)
    t0 = time.perf_counter()
    name = src.manifest.get("recipe", {}).get("name") or root.resolve().name
    report = PublishReport(root, out, repo_id, fmt, tiles, notes=list(src.notes))
    max_bytes = int(max_shard_mb * 1_000_000)
    with staged(out) as stage, executor(scheduler) as ex:
        dropped: list[str] = []
        if fmt == "parquet":
            parts, columns = _stage_parquet(
                stage,
                src,
                ex,
                tiles=tiles,
                max_bytes=max_bytes,
                rows_per_group=rows_per_group,
                progress=progress,
            )
        else:
            parts, dropped = _stage_imagefolder(stage, src, ex, progress)
            base = [
                _Column("image", "image", "Query image (file_name)."),
                *(_Column(s, "image", f"Tile {s} ({s}_file_name).") for s in TILE_SLOTS),
                _Column("sample_id", "string", "Sample id."),
                *(_Column(f"{s}_tile", "string", f"Tile id of slot {s}.") for s in TILE_SLOTS),
                *(c for c in src.label_columns if c.name not in dropped),
                _Column("sample_json", "string", "The per-sample JSON document, verbatim."),
            ]
            columns = dict.fromkeys(src.views, base)
        card = _CardInput(
            repo_id=repo_id,
            license=license,
            pretty_name=pretty_name or str(name),
            fmt=fmt,
            tiles=tiles,
            parts=parts,
            columns=columns,
            validation=validation,
            dropped=dropped,
            sizes=_listing(stage.path),
            rows_per_group=rows_per_group,
        )
        stage.write_text("README.md", _card_text(src, card))
        stage.flush()
        listing = _listing(stage.path)
        stage.write_json(
            STAGING_MARKER,
            {
                "format": "bearing-data hub staging",
                "version": 1,
                "repo_id": repo_id,
                "dataset": root.resolve().name,
                "publish_format": fmt,
                "files": listing,
            },
        )
    report.parts = parts
    report.files = listing
    report.rows = sum(p.rows for p in parts if p.config in VIEWS)
    report.seconds = time.perf_counter() - t0
    return report


def _resume_report(root: Path, out: Path, repo_id: str) -> PublishReport:
    marker = out / STAGING_MARKER
    try:
        data = json.loads(marker.read_text())
        files = {str(k): int(v) for k, v in data["files"].items()}
        staged_for, fmt = str(data["repo_id"]), str(data.get("publish_format", "parquet"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise OutputPathError(
            f"'{out}' is not a complete staging folder (no readable {STAGING_MARKER})",
            "stage again: drop --resume and give a new or empty --out",
        ) from None
    if staged_for != repo_id:
        raise ParameterError(
            f"'{out}' was staged for '{staged_for}', not '{repo_id}'",
            "give the same --repo-id, or stage again into a new folder",
        )
    for rel, size in files.items():
        p = out / safe_relpath(rel)
        if not p.is_file() or p.stat().st_size != size:
            raise OutputPathError(
                f"staged file '{rel}' is missing or changed in '{out}'",
                "stage again: drop --resume and give a new or empty --out",
            )
    return PublishReport(root, out, repo_id, fmt, "table", files=files)


# ----------------------------------------------------------------------------- upload


def _scrub(text: str, token: str) -> str:
    one = " ".join(text.split())
    return one.replace(token, "***") if token else one


def upload_folder(out: Path, repo_id: str, token: str, *, private: bool = False) -> str:
    """Create the dataset repo (if new) and upload ``out`` resumably; return the repo URL.

    Uses ``HfApi.upload_large_folder`` where the installed huggingface_hub has it, else
    ``upload_folder`` (huggingface_hub 2: multi-commit and resumable through Xet).
    """
    hub = _import_hub()
    api = hub.HfApi(token=token)
    try:
        api.create_repo(
            repo_id, repo_type="dataset", private=True if private else None, exist_ok=True
        )
        large = getattr(api, "upload_large_folder", None)
        if callable(large):
            large(
                repo_id=repo_id,
                folder_path=str(out),
                repo_type="dataset",
                private=True if private else None,
                ignore_patterns=[STAGING_MARKER],
            )
        else:
            api.upload_folder(
                repo_id=repo_id,
                folder_path=str(out),
                repo_type="dataset",
                commit_message=f"Upload dataset with bearing-data {__version__}",
                ignore_patterns=[STAGING_MARKER],
            )
    except Exception as exc:  # any client or HTTP failure becomes one line, token scrubbed
        first = _scrub(str(exc), token).split(". ")[0][:300]
        raise HubError(
            f"upload to the Hub dataset '{repo_id}' failed ({type(exc).__name__}: {first})",
            f"check the token's write access and the network, then re-run with --resume "
            f"--out {out} to continue",
        ) from None
    return f"https://huggingface.co/datasets/{repo_id}"


def publish(
    root: Path,
    *,
    repo_id: str,
    out: Path | None = None,
    dry_run: bool = False,
    private: bool = False,
    force: bool = False,
    fmt: str = "parquet",
    tiles: str = "table",
    license: str = DEFAULT_LICENSE,
    pretty_name: str | None = None,
    max_shard_mb: float = DEFAULT_MAX_SHARD_MB,
    rows_per_group: int = ROWS_PER_GROUP,
    resume: bool = False,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
) -> PublishReport:
    """Stage ``root`` for the Hub in ``out`` and (unless ``dry_run``) upload it to ``repo_id``.

    Refuses an invalid repo id, a missing token (without ``dry_run``), a non-empty ``out``
    (unless ``resume``: upload a folder staged before) and a dataset that fails validation
    (unless ``force``). Nothing is written before these checks pass. ``scheduler`` runs the
    staging work units (default: in this process); the staged bytes do not depend on it.
    """
    _check_options(fmt, tiles, license, max_shard_mb, rows_per_group)
    check_repo_id(repo_id)
    _import_pyarrow()
    out = out if out is not None else default_out(root)
    token = None if dry_run else find_token()
    if not dry_run and not token:
        raise HubError(TOKEN_MISSING, "or pass --dry-run to stage without uploading")
    if resume:
        report = _resume_report(root, out, repo_id)
    else:
        if not (root / layout.MANIFEST).is_file():
            raise DatasetError(
                f"'{root}' is not a bearing-data dataset (no manifest.json)",
                "give the folder made by 'bearing-data build'",
            )
        _check_out(root, out)
        passed, problems, messages = validation_summary(root, progress)
        if not passed and not force:
            first = f": {messages[0]}" if messages else ""
            raise DatasetError(
                f"dataset '{root}' fails validation ({problems:,} problem(s){first})",
                f"run bearing-data validate {root} and fix them, or pass --force to publish anyway",
            )
        report = stage_hub_folder(
            root,
            out,
            repo_id=repo_id,
            fmt=fmt,
            tiles=tiles,
            license=license,
            pretty_name=pretty_name,
            max_shard_mb=max_shard_mb,
            rows_per_group=rows_per_group,
            validation=(passed, problems, force),
            progress=progress,
            scheduler=scheduler,
        )
        report.validation = (passed, problems)
    if not dry_run:
        assert token is not None
        report.url = upload_folder(out, repo_id, token, private=private)
        report.uploaded = True
    return report
