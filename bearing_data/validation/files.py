"""The files pass: paths, existence, manifest listing, then one threaded (or pooled) read of
every listed or referenced file.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.errors import OutputPathError
from bearing_data.io.staging import STAGING_PREFIX, resolves_inside, safe_relpath
from bearing_data.parallel import Scheduler, executor
from bearing_data.progress import Progress
from bearing_data.validation.inspection import _FilePlan, _FileResult, _inspect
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


def _table_refs(refs: dict[str, str], name: str, df: pd.DataFrame, columns: Iterable[str]) -> None:
    """Paths a table refers to, each with the first row that does."""
    rows = _Rows(_Collector(0), name, df, "sample_id")
    for column in columns:
        if column not in df.columns:
            continue
        values = _text(df, column)
        for i in np.flatnonzero(~df[column].duplicated().to_numpy()):
            p = values[i]
            if isinstance(p, str) and p:
                refs.setdefault(p, f"{rows.where(int(i))}, {column}")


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


@dataclass(frozen=True)
class _ChunkTask:
    """A work unit of the files pass: some files of one dataset."""

    root: Path
    plans: tuple[_FilePlan, ...]
    deep: bool


def _inspect_chunk(task: _ChunkTask) -> list[_FileResult]:
    return [_inspect(task.root, p, task.deep) for p in task.plans]


@dataclass(frozen=True)
class _FilesPass:
    """What :func:`_check_files` counted, and the valid sample JSONs' fields by metadata row."""

    stats: dict[str, int]
    samples: list[tuple[int, str, tuple[Any, ...]]]


def _check_files(
    root: Path,
    col: _Collector,
    listed: dict[str, tuple[int, str]] | None,
    refs: dict[str, str],
    sample_rows: Mapping[str, int],
    shapes: Mapping[str, tuple[int, int]],
    deep: bool,
    threads: int,
    progress: Progress,
    scheduler: Scheduler | None = None,
) -> _FilesPass:
    """Paths, existence and manifest listing, then one threaded read of every listed or
    referenced file (hashlib, file reads and image decoding release the GIL)."""
    for rel, where in list(refs.items()):
        if (why := _escape_reason(rel)) is not None:
            col.add("paths.escape", where, f"{rel!r}: {why}", "a path inside the dataset root")
            del refs[rel]
    on_disk, links = _walk(root)
    for rel in links:
        col.add("paths.escape", rel, "a symbolic link out of the dataset", "a file inside it")
    wanted = set(listed or ()) | set(refs)
    for rel in sorted(wanted - on_disk):
        if rel in refs:
            col.add("files.exist", refs[rel], f"{rel}: no such file", "the file it names")
        else:
            col.add("files.exist", rel, "no such file", "the file manifest.json lists")
    if listed is not None:
        for rel in sorted(on_disk - set(listed) - {layout.MANIFEST, layout.CROISSANT}):
            col.add("manifest.listed", rel, "not in manifest.json", "listed with size and sha256")
    plans = [
        _FilePlan(rel, (listed or {}).get(rel), shapes.get(rel), sample_rows.get(rel))
        for rel in sorted(wanted & on_disk)
    ]
    progress.start("checking files", len(plans))
    chunks = [plans[i : i + 256] for i in range(0, len(plans), 256)]
    n_bytes = 0
    samples: list[tuple[int, str, tuple[Any, ...]]] = []

    def work(chunk: list[_FilePlan]) -> list[_FileResult]:
        return [_inspect(root, p, deep) for p in chunk]

    def take(chunk: list[_FilePlan], results: list[_FileResult]) -> None:
        nonlocal n_bytes
        for plan, res in zip(chunk, results, strict=True):
            n_bytes += res.size
            for raw in res.raws:
                col.add(*raw)
            if res.values is not None and plan.sample_row is not None:
                samples.append((plan.sample_row, plan.rel, res.values))
        progress.advance(len(chunk))

    if scheduler is not None and scheduler.n_workers > 1:
        # Decoding is CPU-bound: chunks of files as work units on worker processes.
        tasks = [_ChunkTask(root, tuple(c), deep) for c in chunks]
        with executor(scheduler) as ex:
            ex.map(_inspect_chunk, tasks, lambda i, res: take(chunks[i], res))
    else:
        with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="validate") as pool:
            for chunk, results in zip(chunks, pool.map(work, chunks), strict=True):
                take(chunk, results)
    stats = {"files": len(plans), "bytes": n_bytes, "sample_jsons": len(sample_rows)}
    return _FilesPass(stats, samples)
