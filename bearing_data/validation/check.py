"""``check_dataset``: every check of :data:`CHECKS` over a dataset."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.io.staging import check_output_path
from bearing_data.parallel import Executor, Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.validation.counts import _check_counts
from bearing_data.validation.files import (
    _PATH_COLUMNS,
    _FilesRun,
    _image_shapes,
    _listed,
    _plan_files,
    _Refs,
    _sample_rows,
    _table_refs,
)
from bearing_data.validation.grid import _check_blocks_rows, _check_city_ids, _check_tiles_rows
from bearing_data.validation.labels import _check_metadata_rows
from bearing_data.validation.records import (
    _check_cities,
    _load_json_doc,
    _read_table,
    _schema_findings,
    _table_findings,
)
from bearing_data.validation.report import CHECKS, ValidationReport, _Collector
from bearing_data.validation.rows import _City, _text
from bearing_data.validation.samples import _check_sample_match
from bearing_data.validation.split_files import _SPLIT_CHECKS, _check_splits, _split_files

__all__ = ["check_dataset"]

#: Tables that some steps add (``sample --poses``, ``score``), checked when present.
_OPTIONAL_TABLES = (
    (layout.POSE_REPORT, "pose-report"),
    (layout.MISREGISTRATION, "misregistration"),
)

#: Tables of the weather variants (``bearing-data augment``).
_VARIANT_TABLES = f"{layout.WEATHER_DIR}/*/{layout.METADATA}"


def _ext_of(manifest: Mapping[str, Any] | None) -> str:
    """The dataset's image format from its recipe (jpg when unknown)."""
    recipe = manifest.get("recipe") if isinstance(manifest, dict) else None
    output = recipe.get("output") if isinstance(recipe, dict) else None
    fmt = output.get("image_format") if isinstance(output, dict) else None
    return fmt if fmt in ("jpg", "png") else "jpg"


@contextmanager
def _workers(scheduler: Scheduler | None) -> Iterator[Executor | None]:
    """Worker processes for the files pass when ``scheduler`` asks for more than one (or for
    Dask), started now so that they start up while the tables are read; else None."""
    if scheduler is None or (scheduler.kind == "local" and scheduler.n_workers <= 1):
        yield None
        return
    with executor(scheduler) as ex:
        ex.warm_up("bearing_data.validation.inspection")
        yield ex


def check_dataset(
    root: Path,
    *,
    deep: bool = False,
    max_errors: int = 20,
    threads: int | None = None,
    progress: Progress = NULL_PROGRESS,
    scheduler: Scheduler | None = None,
    json_out: Path | None = None,
) -> ValidationReport:
    """Run every check of :data:`CHECKS` over a dataset (``files.decode`` only with ``deep``).

    Findings are listed up to ``max_errors`` and counted all. Every file the manifest lists or
    a table references is read once, for its size, sha256 and header bytes; ``deep`` also
    decodes every image. The reads run in work units of one folder each (a block's patches
    and JSONs): on the ``scheduler``'s worker processes when it has more than one worker (or
    is Dask), else on ``threads`` threads (default: up to 4). They start as soon as the
    tables are read, while the table and label checks run here; the report is the same for
    any number of workers or threads. A negative ``max_errors`` is a
    :class:`ParameterError`, a missing ``root`` a :class:`DatasetError`. With ``json_out``
    the report is also written there as JSON (the path is checked before any work).
    """
    if json_out is not None:
        check_output_path(json_out, "--json")
    if max_errors < 0:
        raise ParameterError(f"--max-errors is {max_errors}", "give 0 or more")
    if not root.is_dir():
        raise DatasetError(
            f"dataset folder '{root}' does not exist",
            "give the folder made by 'bearing-data build'",
        )
    t0 = time.perf_counter()
    with _workers(scheduler) as ex:
        col, stats = _run_checks(root, deep, max_errors, threads, progress, ex)
    report = ValidationReport(
        root=str(root),
        findings=tuple(col.findings),
        counts={k: n for k, n in col.counts.items() if n},
        checks=tuple(c for c in CHECKS if c in col.ran),
        seconds=time.perf_counter() - t0,
        deep=deep,
        max_errors=max_errors,
        stats=stats,
    )
    if json_out is not None:
        report.write_json(json_out)
    return report


_TABLES = (
    (layout.TILES_TABLE, "tiles"),
    (layout.BLOCKS_TABLE, "blocks"),
    (layout.METADATA, "metadata"),
)


def _run_checks(
    root: Path,
    deep: bool,
    max_errors: int,
    threads: int | None,
    progress: Progress,
    ex: Executor | None,
) -> tuple[_Collector, dict[str, int]]:
    """Every check, the files pass overlapping the others. Each group of checks reports to a
    collector of its own, merged at the end in the order of the report (manifest, cities,
    tables, rows, files, counts, splits), so the order does not depend on which ran first."""
    part = {
        name: _Collector(max_errors)
        for name in ("manifest", "cities", "tables", "rows", "files", "counts")
    }
    refs: _Refs = {
        layout.TILES_TABLE: "the dataset layout",
        layout.BLOCKS_TABLE: "the dataset layout",
    }
    manifest: Any = None
    finite = False
    with part["manifest"].guard(layout.MANIFEST, "schema.manifest"):
        manifest, finite = _load_json_doc(
            root, layout.MANIFEST, part["manifest"], "schema.manifest"
        )
    cities: dict[str, _City] = {}
    with part["cities"].guard("cities", "schema.city", "schema.sidecar", "ids.city"):
        cities = _check_cities(root, part["cities"], refs)
    # Tables: read now (the files pass needs their paths), checked while the files are read.
    tables: dict[str, tuple[str, str, _Collector, pd.DataFrame | None]] = {}
    for rel, schema in [*_TABLES, *((r, s) for r, s in _OPTIONAL_TABLES if (root / r).is_file())]:
        tables[rel] = _read_guarded(root, rel, schema, max_errors)
    variants = [p.relative_to(root).as_posix() for p in sorted(root.glob(_VARIANT_TABLES))]
    for rel in variants:
        tables[rel] = _read_guarded(root, rel, "metadata", max_errors)
    tiles, meta = tables[layout.TILES_TABLE][3], tables[layout.METADATA][3]
    if meta is not None:
        refs[layout.METADATA] = "the dataset layout"
    checks = [
        "paths.escape",
        "files.exist",
        "files.size",
        "files.format",
        "manifest.checksum",
        "manifest.listed",
        "schema.sample",
        *(["files.decode"] if deep else []),
    ]
    files = part["files"]
    run: _FilesRun | None = None
    with files.guard("files", *checks):
        listed = _listed(files, manifest)
        if tiles is not None:
            _table_refs(refs, layout.TILES_TABLE, tiles, ["path"])
        if meta is not None:
            _table_refs(refs, layout.METADATA, meta, _PATH_COLUMNS)
        for rel in variants:
            if (df := tables[rel][3]) is not None:
                _table_refs(refs, rel, df, _PATH_COLUMNS)
        shapes = _image_shapes(meta, tiles, cities) if deep else {}
        sample_rows = _sample_rows(meta)
        plans = _plan_files(root, files, listed, refs, sample_rows, shapes)
        run = _FilesRun(root, plans, deep, threads or min(4, os.cpu_count() or 1), progress, ex)
    try:
        _while_reading(part, manifest, finite, tables, cities)
        stats: dict[str, int] = {"samples": 0 if meta is None else len(meta)}
        stats["cities"] = len(cities)
        if run is not None:
            with files.guard("files", *checks):
                done = run.finish(files, len(sample_rows))
                stats |= done.stats
                if meta is not None:
                    with files.guard("samples.match", "samples.match"):
                        _check_sample_match(files, meta, done.rows, done.rels, done.columns)
    finally:
        if run is not None:
            run.close()
    tail = part["counts"]
    with tail.guard("manifest counts", "manifest.counts"):
        _check_counts(tail, manifest, {n: tables[n][3] for n, _ in _TABLES}, cities)
    split_files = _split_files(root)
    if split_files:
        with tail.guard("splits", *_SPLIT_CHECKS):
            _check_splits(tail, split_files, meta)
    col = _Collector(max_errors)
    col.extend(part["manifest"])
    col.extend(part["cities"])
    for _, _, table_col, _ in tables.values():
        col.extend(table_col)
    for name in ("rows", "files", "counts"):
        col.extend(part[name])
    return col, stats


def _read_guarded(
    root: Path, rel: str, schema: str, max_errors: int
) -> tuple[str, str, _Collector, pd.DataFrame | None]:
    """A table read into a collector of its own: (rel, schema, collector, frame or None)."""
    col = _Collector(max_errors)
    df = None
    with col.guard(rel, *_table_checks(rel, schema)):
        df = _read_table(root, col, rel, schema)
    return rel, schema, col, df


def _table_checks(rel: str, schema: str) -> tuple[str, ...]:
    """The checks the old report named for a table: optional tables have no ids."""
    if any(rel == r for r, _ in _OPTIONAL_TABLES):
        return ("columns", f"schema.{schema}")
    return ("columns", f"schema.{schema}", "ids.unique")


def _while_reading(
    part: Mapping[str, _Collector],
    manifest: Any,
    finite: bool,
    tables: Mapping[str, tuple[str, str, _Collector, pd.DataFrame | None]],
    cities: Mapping[str, _City],
) -> None:
    """The checks that need no file read: manifest schema, tables, their rows and labels."""
    with part["manifest"].guard(layout.MANIFEST, "schema.manifest"):
        if manifest is not None:
            mcol = part["manifest"]
            _schema_findings(
                mcol, "schema.manifest", layout.MANIFEST, "manifest", manifest, finite=finite
            )
    for rel, schema, table_col, df in tables.values():
        if df is not None:
            with table_col.guard(rel, *_table_checks(rel, schema)):
                _table_findings(table_col, rel, schema, df)
    tiles, blocks, meta = (tables[n][3] for n, _ in _TABLES)
    rows = part["rows"]
    with rows.guard("tiles.csv and blocks.csv", "tiles.grid", "tiles.block", "ids.city"):
        for name, df, check_rows in (
            (layout.TILES_TABLE, tiles, _check_tiles_rows),
            (layout.BLOCKS_TABLE, blocks, _check_blocks_rows),
        ):
            if df is not None:
                check_rows(rows, df, cities)
                _check_city_ids(rows, name, df, cities)
    if meta is not None:
        tile_paths = (
            dict(zip(_text(tiles, "tile_id"), _text(tiles, "path"), strict=False))
            if tiles is not None
            else {}
        )
        _check_metadata_rows(rows, meta, cities, tile_paths, _ext_of(manifest))
