"""``check_dataset``: every check of :data:`CHECKS` over a dataset."""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.io.staging import check_output_path
from bearing_data.parallel import Scheduler
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.validation.counts import _check_counts
from bearing_data.validation.files import (
    _PATH_COLUMNS,
    _check_files,
    _image_shapes,
    _listed,
    _sample_rows,
    _table_refs,
)
from bearing_data.validation.grid import _check_blocks_rows, _check_city_ids, _check_tiles_rows
from bearing_data.validation.labels import _check_metadata_rows
from bearing_data.validation.records import (
    _check_cities,
    _check_table,
    _load_json,
    _schema_findings,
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
    a table references is read once, on ``threads`` threads (default: up to 4), for its size,
    sha256 and header bytes; ``deep`` also decodes every image. With a ``scheduler`` of more
    than one worker the reads run on worker processes instead (decoding is CPU-bound).
    A negative ``max_errors`` is a :class:`ParameterError`, a missing ``root`` a
    :class:`DatasetError`. With ``json_out`` the report is also written there as JSON (the
    path is checked before any work).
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
    col = _Collector(max_errors)
    threads = threads or min(4, os.cpu_count() or 1)
    refs: dict[str, str] = {
        layout.TILES_TABLE: "the dataset layout",
        layout.BLOCKS_TABLE: "the dataset layout",
    }
    manifest: Any = None
    with col.guard(layout.MANIFEST, "schema.manifest"):
        manifest = _load_json(root, layout.MANIFEST, col, "schema.manifest")
        if manifest is not None:
            _schema_findings(col, "schema.manifest", layout.MANIFEST, "manifest", manifest)
    cities: dict[str, _City] = {}
    with col.guard("cities", "schema.city", "schema.sidecar", "ids.city"):
        cities = _check_cities(root, col, refs)
    tables: dict[str, pd.DataFrame | None] = {}
    for name, schema in (
        (layout.TILES_TABLE, "tiles"),
        (layout.BLOCKS_TABLE, "blocks"),
        (layout.METADATA, "metadata"),
    ):
        tables[name] = None
        with col.guard(name, "columns", f"schema.{schema}", "ids.unique"):
            tables[name] = _check_table(root, col, name, schema)
    tiles, blocks, meta = (
        tables[n] for n in (layout.TILES_TABLE, layout.BLOCKS_TABLE, layout.METADATA)
    )
    if meta is not None:
        refs[layout.METADATA] = "the dataset layout"
    for rel, schema in _OPTIONAL_TABLES:
        if (root / rel).is_file():  # written by later steps; skipped when absent
            with col.guard(rel, "columns", f"schema.{schema}"):
                _check_table(root, col, rel, schema)
    variants: dict[str, pd.DataFrame] = {}
    for path in sorted(root.glob(_VARIANT_TABLES)):
        rel = path.relative_to(root).as_posix()
        with col.guard(rel, "columns", "schema.metadata", "ids.unique"):
            if (df := _check_table(root, col, rel, "metadata")) is not None:
                variants[rel] = df
    with col.guard("tiles.csv and blocks.csv", "tiles.grid", "tiles.block", "ids.city"):
        for name, df, check_rows in (
            (layout.TILES_TABLE, tiles, _check_tiles_rows),
            (layout.BLOCKS_TABLE, blocks, _check_blocks_rows),
        ):
            if df is not None:
                check_rows(col, df, cities)
                _check_city_ids(col, name, df, cities)
    if meta is not None:
        tile_paths = (
            dict(zip(_text(tiles, "tile_id"), _text(tiles, "path"), strict=False))
            if tiles is not None
            else {}
        )
        _check_metadata_rows(col, meta, cities, tile_paths, _ext_of(manifest))
    stats: dict[str, int] = {"samples": 0 if meta is None else len(meta), "cities": len(cities)}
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
    with col.guard("files", *checks):
        listed = _listed(col, manifest)
        if tiles is not None:
            _table_refs(refs, layout.TILES_TABLE, tiles, ["path"])
        if meta is not None:
            _table_refs(refs, layout.METADATA, meta, _PATH_COLUMNS)
        for rel, df in variants.items():
            _table_refs(refs, rel, df, _PATH_COLUMNS)
        shapes = _image_shapes(meta, tiles, cities) if deep else {}
        done = _check_files(
            root, col, listed, refs, _sample_rows(meta), shapes, deep, threads, progress, scheduler
        )
        stats |= done.stats
        if meta is not None:
            with col.guard("samples.match", "samples.match"):
                _check_sample_match(col, meta, done.samples)
    with col.guard("manifest counts", "manifest.counts"):
        _check_counts(col, manifest, tables, cities)
    split_files = _split_files(root)
    if split_files:
        with col.guard("splits", *_SPLIT_CHECKS):
            _check_splits(col, split_files, meta)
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
