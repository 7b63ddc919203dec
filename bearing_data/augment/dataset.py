"""Weather augmentation of a dataset's query images (``augment``): which rows, the tasks, the
files written, the tables and the manifest section.

:func:`augment_dataset` writes the paper's training protocol (20 % of the training samples each
for illumination, fog, rain and snow, at most one per sample) or an evaluation variant of a split
with every query under one condition. Seeds are per sample
(:func:`bearing_data.seeds.weather_seed`), so the result does not depend on sample order or
worker count.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.augment.functional import apply_weather, mixed_condition
from bearing_data.augment.specs import ALBUMENTATIONS_VERSION, CONDITIONS, EVAL_CONDITIONS, SPECS
from bearing_data.dataset import (
    dataset_files,
    read_sample_json,
    select_split,
    update_sample_json,
)
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.estimate import Estimate, SizeCheck, estimate_augment, preflight
from bearing_data.io.codecs import encode_image, read_image
from bearing_data.io.manifest import read_manifest, update_manifest
from bearing_data.io.staging import Stage, staged
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.parallel import Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.seeds import weather_rank, weather_seed

__all__ = [
    "SEED_DERIVATION",
    "WEATHER_COLUMNS",
    "AugmentReport",
    "augment_dataset",
    "augmented_path",
    "dataset_weather_seed",
    "variant_table",
]

#: Columns the augmentation adds to metadata tables.
WEATHER_COLUMNS: tuple[str, ...] = ("weather", "weather_params", "weather_path")

SEED_DERIVATION = (
    "per sample: numpy.random.SeedSequence(seed, spawn_key=(key(sample_id), 0)), first 64-bit "
    "word; per condition: SeedSequence(sample_seed, spawn_key=(key(condition),)) gives one seed "
    "per albumentations transform; key = first 8 bytes (little-endian) of sha256(text)"
)
_VIEW_COLUMNS = {"sat": "sat_path", "uav": "uav_path", "query": "query_path"}
_VIEW_NAMES = {"sat": "satellite", "uav": "uav", "query": "query"}
#: How to get a view's images, for a dataset that has none.
_VIEW_FIX = {
    "uav": "render or attach UAV views first, or use --view sat",
    "query": "give the city a second image with the recipe key 'query: {image: PATH}' and "
    "rebuild, or use --view sat",
}


def augmented_path(rel: str, condition: str) -> str:
    """Where the ``condition`` version of image ``rel`` goes: beside it, ``{stem}.{cond}.{ext}``."""
    p = PurePosixPath(rel)
    return str(p.with_name(f"{p.stem}.{condition}{p.suffix}"))


def variant_table(condition: str) -> str:
    """The metadata table of an evaluation variant."""
    return f"{layout.WEATHER_DIR}/{condition}/{layout.METADATA}"


def dataset_weather_seed(root: Path) -> int:
    """The seed a dataset is (or would be) augmented with: its last augment's, else the recipe's."""
    return _manifest_weather_seed(read_manifest(root))


def _manifest_weather_seed(manifest: dict[str, Any]) -> int:
    seed = manifest.get("augment", {}).get("seed")
    if seed is None:
        seed = manifest.get("seeds", {}).get("root_seed", manifest.get("recipe", {}).get("seed", 0))
    return int(seed)


@dataclass
class AugmentReport:
    """What an augment run wrote."""

    root: Path
    table: str
    counts: dict[str, int]
    images: int
    seconds: float = 0.0
    #: The pre-flight estimate (a dry run stops after it, with nothing written).
    estimate: Estimate | None = None


@dataclass(frozen=True)
class _Task:
    sample_id: str
    src: str
    dst: str
    condition: str
    seed: int


def _run_task(root: Path, quality: int, task: _Task) -> tuple[bytes, dict[str, Any]]:
    """Read, augment and encode one image."""
    image, params = apply_weather(
        read_image(root / task.src, rgb=True, fix="rebuild the dataset"), task.condition, task.seed
    )
    fmt = PurePosixPath(task.dst).suffix.lstrip(".").lower().replace("jpeg", "jpg")
    return encode_image(image, fmt, quality), params


@dataclass(frozen=True)
class _Chunk:
    """A work unit: some augmentation tasks of one dataset."""

    root: Path
    quality: int
    tasks: tuple[_Task, ...]


def _run_chunk(chunk: _Chunk) -> list[tuple[bytes, dict[str, Any]]]:
    return [_run_task(chunk.root, chunk.quality, t) for t in chunk.tasks]


def _chunks(root: Path, quality: int, tasks: list[_Task], workers: int) -> list[_Chunk]:
    """Tasks in chunks: big enough to amortise the hand-off, small enough to balance workers."""
    size = max(1, min(64, len(tasks) // (4 * workers) or 1))
    return [_Chunk(root, quality, tuple(tasks[i : i + size])) for i in range(0, len(tasks), size)]


def _params_text(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True, separators=(",", ":")) if params else ""


def _weather_paths(table: pd.DataFrame) -> set[str]:
    if "weather_path" not in table.columns:
        return set()
    return {str(p) for p in table["weather_path"].dropna() if str(p)}


def _referenced(root: Path, skip: str) -> set[str]:
    """Augmented images that the dataset's tables other than ``skip`` point at."""
    names = [
        layout.METADATA,
        *sorted(
            str(p.relative_to(root)) for p in root.glob(f"{layout.WEATHER_DIR}/*/{layout.METADATA}")
        ),
    ]
    refs: set[str] = set()
    for name in names:
        if name != skip and (root / name).is_file():
            refs |= _weather_paths(read_table(root / name))
    return refs


def _check_args(
    protocol: str, view: str, condition: str | None, seed: int | None, fraction: float, workers: int
) -> None:
    """Refuse impossible options before any file is read."""
    if condition is not None and condition not in EVAL_CONDITIONS:
        raise ParameterError(
            f"--condition '{condition}' is not a weather condition",
            f"choose from {', '.join(EVAL_CONDITIONS)}",
        )
    if protocol != "paper":
        raise ParameterError(f"unknown protocol '{protocol}'", "use --protocol paper")
    if view not in _VIEW_COLUMNS:
        raise ParameterError(f"unknown view '{view}'", "use --view sat, uav or query")
    if not 0 < fraction <= 1 / len(CONDITIONS):
        raise ParameterError(
            f"--fraction {fraction} must be in (0, 0.25]",
            "each of the four conditions takes this share of the split, at most one per sample",
        )
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    if workers < 0:
        raise ParameterError(f"--workers is {workers}", "give 1 or more (0: all cores)")


def _assign(
    rows: pd.DataFrame, condition: str | None, seed: int, fraction: float
) -> dict[str, str]:
    """sample id -> condition of every sample that gets an augmented image."""
    sids = rows["sample_id"].astype(str)
    if condition is None:  # the paper protocol: disjoint shares, in a per-sample random order
        order = sorted(sids, key=lambda s: (weather_rank(seed, s), s))
        k = round(fraction * len(order))
        return {sid: c for i, c in enumerate(CONDITIONS) for sid in order[i * k : (i + 1) * k]}
    if condition == "normal":
        return {}
    if condition == "mixed":
        return {sid: mixed_condition(weather_seed(seed, sid)) for sid in sids}
    return dict.fromkeys(sids, condition)


_Result = tuple[str, str, dict[str, Any]]  # condition, augmented image path, params
_NONE: _Result = ("none", "", {})


def _with_weather(table: pd.DataFrame, results: dict[str, _Result]) -> pd.DataFrame:
    """``table`` with the weather columns filled from ``results`` ("none" elsewhere)."""
    out = table.copy().reset_index(drop=True)
    got = [results.get(sid, _NONE) for sid in out["sample_id"].astype(str)]
    out["weather"] = [r[0] for r in got]
    out["weather_params"] = [_params_text(r[2]) for r in got]
    out["weather_path"] = [r[1] for r in got]
    return out


def _write_sample_weather(
    stage: Stage, table: pd.DataFrame, results: dict[str, _Result], view: str, seeds: dict[str, int]
) -> None:
    """Give every sample's JSON its ``weather`` object; rewrite only the ones that change.
    ``seeds``: the augmentation seed of every sample in ``results``."""
    for sid, rel in zip(
        table["sample_id"].astype(str), table["json_path"].astype(str), strict=True
    ):
        cond, path, params = results.get(sid, _NONE)
        weather = {
            "condition": cond,
            "params": params,
            "image_path": path or None,
            "view": _VIEW_NAMES[view],
            "seed": seeds[sid] if path else None,
        }
        record = read_sample_json(stage.root, rel)
        if record.get("weather") != weather:
            stage.write_bytes(rel, update_sample_json(record, "weather", weather))


def _manifest_section(seed: int, condition: str | None, run: dict[str, Any]) -> dict[str, Any]:
    section: dict[str, Any] = {
        "seed": seed,
        "seed_derivation": SEED_DERIVATION,
        "library": f"albumentations=={ALBUMENTATIONS_VERSION}",
        "conditions": {name: spec.to_dict() for name, spec in SPECS.items()},
    }
    if condition is None:
        section["paper"] = run
    else:
        section["variants"] = {condition: run}
    return section


def _resolve_seed(manifest: dict[str, Any], seed: int | None) -> int:
    """The requested seed, or the dataset's (its ``manifest``'s); refuse one that differs from
    an earlier run's."""
    previous = manifest.get("augment", {}).get("seed")
    if seed is None:
        return _manifest_weather_seed(manifest)
    if previous is not None and int(previous) != seed:
        raise ParameterError(
            f"the dataset was augmented with seed {previous}, not {seed}",
            f"augmented images are shared between runs: use --seed {previous} or rebuild",
        )
    return seed


def augment_dataset(
    root: Path,
    *,
    protocol: str = "paper",
    split: str | None = None,
    view: str = "sat",
    condition: str | None = None,
    seed: int | None = None,
    fraction: float = 0.2,
    workers: int = 1,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
    size_check: SizeCheck | None = None,
) -> AugmentReport:
    """Augment a dataset's query images (``view``) with weather; tiles are never touched.

    Without ``condition``: the paper protocol on ``split`` (default ``train``): disjoint
    ``fraction`` shares of the split for illumination, fog, rain and snow get an augmented
    image beside the original; metadata.csv gains ``weather``, ``weather_params`` and
    ``weather_path`` and each per-sample JSON a ``weather`` object. With ``condition``: an
    evaluation variant of ``split`` (default ``test``), every query under that condition, in
    ``weather/{condition}/metadata.csv`` (metadata.csv unchanged). ``split="all"`` uses every
    sample and needs no split column. ``seed`` defaults to the dataset's recipe seed. A run
    whose estimate exceeds the free disk or memory is refused before it writes anything
    (``size_check``; see :mod:`bearing_data.estimate`).
    """
    t0 = time.perf_counter()
    _check_args(protocol, view, condition, seed, fraction, workers)
    progress = progress or NULL_PROGRESS
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "run 'bearing-data build' first",
        )
    split = split or ("train" if condition is None else "test")
    meta = read_table(root / layout.METADATA)
    column = _VIEW_COLUMNS[view]
    if column not in meta.columns:
        raise DatasetError(
            f"metadata.csv has no '{column}' column: the dataset has no {view} views",
            _VIEW_FIX[view],
        )
    manifest = read_manifest(root)  # read once: it lists every file of the dataset
    seed = _resolve_seed(manifest, seed)
    rows = select_split(meta, split)
    has_view = rows[column].fillna("").astype(str).str.len() > 0
    rows = rows[has_view]  # with --view uav/query, only the samples that have one
    if rows.empty:
        raise DatasetError(f"no sample of split '{split}' has a {view} view", _VIEW_FIX[view])
    quality = int(manifest.get("recipe", {}).get("output", {}).get("jpeg_quality", 95))
    src_of = dict(zip(rows["sample_id"].astype(str), rows[column].astype(str), strict=True))
    tasks = [
        _Task(sid, src_of[sid], augmented_path(src_of[sid], c), c, weather_seed(seed, sid))
        for sid, c in sorted(_assign(rows, condition, seed, fraction).items())
    ]
    # A query image or sample JSON outside the dataset never gets in (or out) through here.
    dataset_files(root, dict.fromkeys(t.src for t in tasks))
    if condition is None:
        dataset_files(root, dict.fromkeys(meta["json_path"].astype(str)))
    table_name = layout.METADATA if condition is None else variant_table(condition)
    old_table = root / table_name
    old_paths = _weather_paths(read_table(old_table)) if old_table.is_file() else set()
    keep = _referenced(root, skip=table_name) | {t.dst for t in tasks}
    stale = sorted(old_paths - keep)
    scheduler = scheduler or Scheduler(workers=workers)
    sizes = manifest.get("files", {})
    estimate = estimate_augment(
        [(int(sizes.get(t.src, {}).get("size", 0)), t.condition) for t in tasks],
        len(meta) if condition is None else 0,
        len(meta) if condition is None else len(rows),
        (root / layout.MANIFEST).stat().st_size,
        scheduler.n_workers,
    )
    if preflight(estimate, root, size_check):
        return AugmentReport(root, table_name, {}, 0, estimate=estimate)

    results: dict[str, _Result] = {}
    with staged(root) as stage, executor(scheduler) as ex:
        progress.start(f"augment {condition or protocol}", len(tasks))
        chunks = _chunks(root, quality, tasks, scheduler.n_workers)

        def done(i: int, out: list[tuple[bytes, dict[str, Any]]]) -> None:
            chunk = chunks[i].tasks
            stage.write_many((t.dst, data) for t, (data, _) in zip(chunk, out, strict=True))
            for t, (_, params) in zip(chunk, out, strict=True):
                results[t.sample_id] = (t.condition, t.dst, params)
            progress.advance(len(chunk))

        ex.map(_run_chunk, chunks, done, collect=False)
        results = {t.sample_id: results[t.sample_id] for t in tasks}  # task order, not arrival

        if condition is None:
            table = _with_weather(meta, results)
            _write_sample_weather(stage, table, results, view, {t.sample_id: t.seed for t in tasks})
        else:
            table = _with_weather(rows, results)
            table["target_path"] = [
                p or s for p, s in zip(table["weather_path"], table[column], strict=True)
            ]
        stage.write_text(table_name, table_to_csv(table))

        counts = dict.fromkeys((*CONDITIONS, "none"), 0)
        for cond in table["weather"]:
            counts[str(cond)] += 1
        run: dict[str, Any] = {"split": split, "view": view, "table": table_name}
        if condition is None:
            run |= {"protocol": protocol, "fraction": fraction}
        run |= {"counts": counts, "images": len(tasks)}
        update_manifest(stage, {"augment": _manifest_section(seed, condition, run)})
        if stale:  # augmented images no table points at any more leave the file list
            manifest = json.loads((stage.path / layout.MANIFEST).read_text())
            for rel in stale:
                manifest["files"].pop(rel, None)
            stage.write_json(layout.MANIFEST, manifest)
    for rel in stale:
        (root / rel).unlink(missing_ok=True)
    return AugmentReport(root, table_name, counts, len(tasks), time.perf_counter() - t0)
