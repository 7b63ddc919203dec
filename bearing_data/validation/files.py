"""The files pass: paths, existence, manifest listing, then one read of every listed or
referenced file, in work units of one folder each (a block's patches and JSONs) on worker
processes or threads, merged in path order.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.errors import OutputPathError
from bearing_data.io.staging import STAGING_PREFIX, resolves_inside, safe_relpath
from bearing_data.parallel import Executor, Pending
from bearing_data.progress import Progress
from bearing_data.validation.inspection import _FilePlan, _inspect_unit, _UnitResult, _UnitTask
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _City, _num, _Rows, _text

__all__: list[str] = []  # helpers of check_dataset, no public names

#: metadata.csv columns that name files (the last three optional).
_PATH_COLUMNS = (
    "p1_path", "p2_path", "p3_path", "p4_path", "sat_path", "target_path", "json_path",
    "uav_path", "weather_path", "query_path",
)  # fmt: skip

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


def _walk(root: Path) -> tuple[set[str], list[str]]:
    """Every file under ``root`` (POSIX relative paths; staging folders skipped), and the
    symbolic links that point outside it."""
    files: set[str] = set()
    escaping: list[str] = []
    top = str(root.resolve())
    stack: list[tuple[str, str]] = [("", str(root))]
    while stack:
        prefix, folder = stack.pop()
        with os.scandir(folder) as entries:
            for entry in entries:
                rel = prefix + entry.name
                if entry.is_symlink() and not resolves_inside(entry.path, top):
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
        query = cty.record.get("query")
        if isinstance(query, dict) and isinstance(query.get("image"), str):
            shapes[query["image"]] = hw
    if tiles is not None:
        h = _num(tiles, "y1") - _num(tiles, "y0")
        w = _num(tiles, "x1") - _num(tiles, "x0")
        for p, hh, ww in zip(_text(tiles, "path"), h, w, strict=False):
            if isinstance(p, str) and np.isfinite(hh) and np.isfinite(ww):
                shapes[p] = (int(hh), int(ww))
    if meta is not None:
        for column in ("sat_path", "query_path"):
            if column not in meta.columns:
                continue
            for p, s in zip(_text(meta, column), _num(meta, "patch_size"), strict=False):
                if isinstance(p, str) and p and np.isfinite(s):
                    shapes[p] = (int(s), int(s))
    return shapes


class _RowRef(NamedTuple):
    """Where a table refers to a path: its first row and column, worded only when a finding
    needs it (a 90k metadata.csv names 270,000 distinct paths)."""

    rows: _Rows
    row: int
    column: str

    def __str__(self) -> str:
        return f"{self.rows.where(self.row)}, {self.column}"


#: Who refers to each path: a text, or a table row (:class:`_RowRef`).
_Refs = dict[str, "str | _RowRef"]


def _table_refs(refs: _Refs, name: str, df: pd.DataFrame, columns: Iterable[str]) -> None:
    """Paths a table refers to, each with the first row that does."""
    rows = _Rows(_Collector(0), name, df, "sample_id")
    for column in columns:
        if column not in df.columns:
            continue
        values = _text(df, column)
        first = np.flatnonzero(~df[column].duplicated().to_numpy())
        for i, p in zip(first.tolist(), values[first].tolist(), strict=True):
            if isinstance(p, str) and p and p not in refs:
                refs[p] = _RowRef(rows, i, column)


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


#: Most files in one work unit (a block folder holds 200: its patches and their JSONs).
_UNIT_FILES = 512
#: Files that make a unit on their own (city rasters: tens of MB each, seconds to decode).
_ALONE = frozenset({"tif", "tiff"})


def _units(plans: Sequence[_FilePlan]) -> list[tuple[_FilePlan, ...]]:
    """``plans`` (sorted by path) cut into work units: one folder each (at most
    :data:`_UNIT_FILES` files), a city raster alone; in the same order."""
    units: list[tuple[_FilePlan, ...]] = []
    current: list[_FilePlan] = []
    folder = ""
    for plan in plans:
        here, _, name = plan.rel.rpartition("/")
        alone = name.rsplit(".", 1)[-1].lower() in _ALONE
        if current and (alone or here != folder or len(current) >= _UNIT_FILES):
            units.append(tuple(current))
            current = []
        current.append(plan)
        folder = here
        if alone:
            units.append(tuple(current))
            current = []
    if current:
        units.append(tuple(current))
    return units


@dataclass(frozen=True)
class _FilesPass:
    """What the files pass counted, and the valid sample JSONs: their metadata.csv rows,
    paths, and :data:`~bearing_data.validation.samples._MATCH` fields as columns."""

    stats: dict[str, int]
    rows: list[int]
    rels: list[str]
    columns: list[list[Any]]


def _plan_files(
    root: Path,
    col: _Collector,
    listed: dict[str, tuple[int, str]] | None,
    refs: _Refs,
    sample_rows: Mapping[str, int],
    shapes: Mapping[str, tuple[int, int]],
) -> list[_FilePlan]:
    """Paths, existence and manifest listing; then every listed or referenced file that
    exists, to read (sorted by path)."""
    for rel, where in list(refs.items()):
        if (why := _escape_reason(rel)) is not None:
            col.add("paths.escape", str(where), f"{rel!r}: {why}", "a path inside the dataset root")
            del refs[rel]
    on_disk, links = _walk(root)
    for rel in links:
        col.add("paths.escape", rel, "a symbolic link out of the dataset", "a file inside it")
    wanted = set(listed or ()) | set(refs)
    for rel in sorted(wanted - on_disk):
        if rel in refs:
            col.add("files.exist", str(refs[rel]), f"{rel}: no such file", "the file it names")
        else:
            col.add("files.exist", rel, "no such file", "the file manifest.json lists")
    if listed is not None:
        for rel in sorted(on_disk - set(listed) - {layout.MANIFEST, layout.CROISSANT}):
            col.add("manifest.listed", rel, "not in manifest.json", "listed with size and sha256")
    entries = listed or {}
    return [
        _FilePlan(rel, entries.get(rel), shapes.get(rel), sample_rows.get(rel))
        for rel in sorted(wanted & on_disk)
    ]


class _FilesRun:
    """The reads of the files pass, started at once (on worker processes when ``ex`` is
    given, else on ``threads`` threads) so the caller's own checks overlap them; then taken
    in the units' order, so the report is the same for any number of workers."""

    def __init__(
        self,
        root: Path,
        plans: Sequence[_FilePlan],
        deep: bool,
        threads: int,
        progress: Progress,
        ex: Executor | None,
    ) -> None:
        self._n_files = len(plans)
        self._progress = progress
        progress.start("checking files", len(plans))
        tasks = [_UnitTask(root, unit, deep) for unit in _units(plans)]
        self._sizes = [len(t.plans) for t in tasks]
        self._pending: Pending[_UnitResult] | None = None
        self._threads: ThreadPoolExecutor | None = None
        self._futures: list[Future[_UnitResult]] = []
        if ex is not None:
            self._pending = ex.submit(_inspect_unit, tasks)
        else:
            self._threads = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="validate")
            self._futures = [self._threads.submit(_inspect_unit, t) for t in tasks]

    def _ordered(self) -> Iterator[_UnitResult]:
        """Unit results in unit order, as soon as each and all before it are done."""
        if self._pending is None:
            assert self._threads is not None
            try:
                for fut, n in zip(self._futures, self._sizes, strict=True):
                    yield fut.result()
                    self._progress.advance(n)
            finally:
                self.close()
            return
        # results() hands them back in task order, whatever order the workers finish in
        yield from self._pending.results(lambda i, _r: self._progress.advance(self._sizes[i]))

    def close(self) -> None:
        """Drop what has not started (a no-op once :meth:`finish` has run)."""
        if self._threads is not None:
            self._threads.shutdown(wait=True, cancel_futures=True)

    def finish(self, col: _Collector, n_sample_jsons: int) -> _FilesPass:
        """Wait for every unit; their findings into ``col`` in the files' order."""
        n_bytes = 0
        rows: list[int] = []
        rels: list[str] = []
        columns: list[list[Any]] = []
        for res in self._ordered():
            n_bytes += res.size
            for raw in res.raws:
                col.add(*raw)
            rows += res.rows
            rels += res.rels
            if not columns:
                columns = [[] for _ in res.columns]
            for mine, theirs in zip(columns, res.columns, strict=True):
                mine += theirs
        stats = {"files": self._n_files, "bytes": n_bytes, "sample_jsons": n_sample_jsons}
        return _FilesPass(stats, rows, rels, columns)
