"""The ``parquet`` format: one config per view (and a ``tiles`` config), Parquet shards per split.

Each sample config has the splits train / validation / test as
``data/{config}/{split}-{i:05d}-of-{n:05d}.parquet``, one row per sample: ``sample_id``, the
query ``image``, the four tiles, every label column of ``metadata.csv`` and the per-sample
JSON verbatim (``sample_json``). Tiles are published once, as the ``tiles`` config (one row per
tile, split ``train``), and referenced by id (``p1_tile`` .. ``p4_tile``): embedding the four
tiles in every row makes a dataset about five times larger (Bearing-UAV-90K: 360,000 copies of
1,024 tiles), so it is opt-in (``tiles="embed"``: image columns ``p1`` .. ``p4``). Row groups
hold 100 rows, shards stay below ``max_shard_mb``. The shards' row ranges are planned from the
files' sizes before any is written, so each shard is a work unit and the staged bytes are the
same for any number of workers.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from bearing_data.io.codecs import FileRecord, hash_file
from bearing_data.io.staging import Stage
from bearing_data.parallel import Executor
from bearing_data.progress import Progress
from bearing_data.publishing.arrow import (
    arrow_schema,
    arrow_values,
    binary_array,
    image_array,
    import_pyarrow,
    writer_options,
)
from bearing_data.publishing.options import PublishOptions
from bearing_data.publishing.source import (
    HUB_SPLITS,
    SAMPLE_JSON,
    TILE_SLOTS,
    TILES_CONFIG,
    Column,
    Part,
    Source,
    file_size,
    map_units,
    read_file,
    split_rows,
    table_columns,
    tile_id,
)

__all__ = ["stage_parquet"]

_PREFETCH = 4
_READ_THREADS = 4
#: A Parquet file starts with these 4 bytes before its first row group.
_MAGIC_BYTES = 4

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class _Table:
    """Rows to write: typed columns, and per row the files of each image column."""

    columns: list[Column]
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
        pa, _ = import_pyarrow()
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


class _ShardWriter:
    """Writes row groups into stage files ``{prefix}-{k:03d}.partial`` of at most
    ``max_bytes`` each (a file holds at least one row group); the caller names them.

    Files are opened without creating folders: a stage removed after a failure elsewhere is
    not brought back by a worker that is still running.
    """

    def __init__(
        self, stage: Path, prefix: str, schema: Any, options: dict[str, Any], max_bytes: int
    ) -> None:
        self.pa, self.pq = import_pyarrow()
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


def _prefetch(fn: Callable[[T], R], items: Iterable[T], pool: ThreadPoolExecutor) -> Iterator[R]:
    """``map(fn, items)`` with up to ``_PREFETCH`` items computed ahead on ``pool``."""
    pending: deque[Future[R]] = deque()
    for item in items:
        pending.append(pool.submit(fn, item))
        if len(pending) > _PREFETCH:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


def _write_shard(task: _ShardTask) -> _ShardResult:
    """Read a shard's images and JSON documents and write its row groups (a work unit: run
    inline or in a worker process; the bytes depend only on the task)."""
    pa, _ = import_pyarrow()
    table, root, rows_per_group = task.table, task.root, task.rows_per_group
    schema = arrow_schema(pa, table.columns)
    writer = _ShardWriter(
        task.stage, task.prefix, schema, writer_options(pa, table.columns), task.max_bytes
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
                data[name] = [read_file(root, p) for p in paths]
            else:  # tiles: few distinct files, read once
                data[name] = [
                    cache[p] if p in cache else cache.setdefault(p, read_file(root, p))
                    for p in paths
                ]
        texts = (
            [read_file(root, p).rstrip(b"\n") for p in table.json_paths[start:stop]]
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
                        array = image_array(pa, data[col.name], table.images[col.name][start:stop])
                        nbytes += array.nbytes
                    elif col.name == SAMPLE_JSON.name:
                        estimate += sum(len(t) for t in texts)
                        array = binary_array(pa, texts, pa.string())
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
            sizes[rel] = file_size(root, rel)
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
    names = [c.name for c in table.columns if c.kind != "image" and c.name != SAMPLE_JSON.name]
    total = 0
    for start in range(0, table.rows, rows_per_group):
        length = min(rows_per_group, table.rows - start)
        total += sum(table.values[name].slice(start, length).nbytes for name in names)
    return int(total)


def _sample_table(src: Source, rows: NDArray[np.intp], query_col: str, tiles: str) -> _Table:
    pa, _ = import_pyarrow()
    meta = src.meta.iloc[rows]
    what = {"uav_path": "the rendered UAV view", "query_path": "the query-epoch patch"}.get(
        query_col, "the satellite-view patch"
    )
    cols: list[Column] = [
        Column("sample_id", "string", "Sample id: {city}_b{XX}_{YY}_s{NNN}."),
        Column("image", "image", f"Query image: {what} (from {query_col})."),
    ]
    values: dict[str, Any] = {}
    images: dict[str, list[str]] = {"image": meta[query_col].tolist()}
    for slot in TILE_SLOTS:
        paths = meta[f"{slot}_path"].tolist()
        if tiles == "embed":
            cols.append(Column(slot, "image", f"Tile {slot} of the block (see p_slot_order)."))
            images[slot] = paths
        else:
            name = f"{slot}_tile"
            cols.append(
                Column(name, "string", f"Tile id of slot {slot}: a row of the tiles config.")
            )
            values[name] = pa.array([tile_id(src, p) for p in paths], type=pa.string())
    values["sample_id"] = pa.array(meta["sample_id"].tolist(), type=pa.string())
    for col in src.label_columns:
        cols.append(col)
        values[col.name] = arrow_values(pa, col.name, meta[col.name].to_numpy(dtype=str), col.kind)
    cols.append(SAMPLE_JSON)
    return _Table(cols, values, images, meta["json_path"].tolist())


def _tile_table(src: Source) -> _Table:
    pa, _ = import_pyarrow()
    tiles = src.tiles
    used: dict[str, set[str]] = {}
    for slot in TILE_SLOTS:
        for path, split in zip(src.meta[f"{slot}_path"], src.hub_split, strict=True):
            used.setdefault(path, set()).add(str(split))
    labels = table_columns(tiles, "tiles", skip=("tile_id", "path"))
    cols = [
        Column("tile_id", "string", "Tile id: {city}_r{RR}_c{CC}."),
        Column("image", "image", "The tile image."),
        *labels,
        Column(
            "used_by",
            "string",
            "Published splits with a sample using this tile (comma-separated; empty: none).",
        ),
    ]
    values: dict[str, Any] = {"tile_id": pa.array(tiles["tile_id"].tolist(), type=pa.string())}
    for col in labels:
        values[col.name] = arrow_values(pa, col.name, tiles[col.name].to_numpy(dtype=str), col.kind)
    order = {s: i for i, s in enumerate(HUB_SPLITS)}
    values["used_by"] = pa.array(
        [",".join(sorted(used.get(p, ()), key=order.__getitem__)) for p in tiles["path"]],
        type=pa.string(),
    )
    return _Table(cols, values, {"image": tiles["path"].tolist()}, None)


def stage_parquet(
    stage: Stage, src: Source, ex: Executor, options: PublishOptions, progress: Progress
) -> tuple[list[Part], dict[str, list[Column]]]:
    """Plan every config/split's shards, write them as work units on ``ex``, then name them;
    the parts written and each config's columns."""
    max_bytes, rows_per_group = options.max_bytes, options.rows_per_group
    tables: list[tuple[str, str, _Table]] = [
        (config, split, _sample_table(src, rows, query_col, options.tiles))
        for config, query_col in src.views.items()
        for split, rows in split_rows(src, query_col).items()
    ]
    if options.tiles_config:
        tables.append((TILES_CONFIG, HUB_SPLITS[0], _tile_table(src)))
    columns: dict[str, list[Column]] = {}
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

    results = map_units(ex, _write_shard, tasks, done)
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
