"""The build pipeline: ingest or synthesise each city, tile it, sample it, write the manifest.

``tile_into`` and ``sample_dataset`` are the two steps on their own (the ``tile`` and ``sample``
commands); ``build`` runs both for every city of a recipe into a fresh dataset folder. Every
step is staged (see :mod:`bearing_data.output`): a failure leaves the dataset as it was.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import __version__, layout
from bearing_data.city import CityImage, geotiff_georeference, load_city
from bearing_data.dataset import (
    city_ids,
    dataset_city_size,
    dataset_recipe,
    load_dataset_city,
    read_city_record,
)
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.geometry import BlockIndex, GridSpec
from bearing_data.journal import Journal, UnitRecord, write_unit_files
from bearing_data.manifest import SEED_DERIVATION, read_manifest, update_manifest
from bearing_data.metadata import (
    METADATA_COLUMNS,
    merge_city_table,
    read_table,
    sort_table,
    table_to_csv,
)
from bearing_data.output import (
    JOURNAL_DIR,
    Stage,
    finish_interrupted,
    hash_file,
    is_stage,
    staged,
)
from bearing_data.parallel import (
    Executor,
    LastOpened,
    Pending,
    Scheduler,
    executor,
    thread_safe,
)
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.recipes import CitySpec, Recipe
from bearing_data.sampling import SampleContext, render_block
from bearing_data.synth.io import synthetic_city
from bearing_data.tiling import grid_for, make_grid, tile_city, write_city

__all__ = [
    "BlockJob",
    "BlockTask",
    "BuildReport",
    "CityReport",
    "build",
    "ingest_city",
    "run_block_task",
    "sample_dataset",
    "tile_into",
]


@dataclass
class CityReport:
    """What one city contributed."""

    city_id: str
    width: int
    height: int
    tiles: int = 0
    blocks: int = 0
    samples: int = 0
    redraws: int = 0
    dropped: int = 0
    uav: int = 0
    uav_dsm: bool = False


@dataclass
class BuildReport:
    """Counts and timing of a build or step."""

    root: Path
    cities: list[CityReport] = field(default_factory=list)
    seconds: float = 0.0
    invalidated: tuple[str, ...] = ()
    #: Work units found complete in the journal of an interrupted run (not redone).
    resumed_units: int = 0
    #: The previous run had finished everything but moving its files into place.
    resumed_commit: bool = False

    @property
    def samples(self) -> int:
        return sum(c.samples for c in self.cities)

    @property
    def tiles(self) -> int:
        return sum(c.tiles for c in self.cities)

    @property
    def blocks(self) -> int:
        return sum(c.blocks for c in self.cities)


def ingest_city(spec: CitySpec, recipe: Recipe) -> tuple[CityImage, dict[str, Any]]:
    """Load (or generate) one city of a recipe; return it with its provenance record."""
    if spec.synthetic is not None:
        s = spec.synthetic
        city = synthetic_city(spec.id, seed=s.seed, size=s.size, gsd=s.gsd, center=s.center)
        return city, {"kind": "synthetic", "seed": s.seed, "size": s.size, "gsd": s.gsd,
                      "center_lonlat": list(s.center)}  # fmt: skip
    if spec.image is None:  # the recipe schema rules this out; kept for direct API callers
        raise ParameterError(f"city '{spec.id}' has neither image nor synthetic source")
    city = load_city(
        spec.image,
        spec.id,
        tile_size=recipe.grid.tile_size,
        fit=recipe.fit,
        nodata=recipe.nodata,
        dsm_path=spec.dsm,
    )
    return city, {"kind": "file", "path": str(spec.image), "sha256": hash_file(spec.image)}


def _ingest_with_progress(
    spec: CitySpec, recipe: Recipe, progress: Progress
) -> tuple[CityImage, dict[str, Any]]:
    verb = "synthesising" if spec.synthetic is not None else "reading"
    progress.start(f"{verb} {spec.id}", 1)
    city, source = ingest_city(spec, recipe)
    progress.advance(1)
    return city, source


def _tile_city(
    stage: Stage, city: CityImage, source: dict[str, Any], recipe: Recipe, progress: Progress
) -> tuple[CityReport, pd.DataFrame, pd.DataFrame]:
    grid = make_grid(city, recipe.grid)
    write_city(stage, city, grid, source=source)
    progress.start(f"tiling {city.city_id}", grid.n_tile_rows * grid.n_tile_cols)
    tiles_df, blocks_df = tile_city(stage, city, grid, recipe.output, progress.advance)
    report = CityReport(city.city_id, city.width, city.height, len(tiles_df), len(blocks_df))
    return report, tiles_df, blocks_df


def _city_unit(
    stage: Stage,
    journal: Journal,
    done: dict[str, UnitRecord],
    spec: CitySpec,
    recipe: Recipe,
    progress: Progress,
) -> tuple[CityReport, pd.DataFrame, pd.DataFrame]:
    """Ingest (or synthesise) and tile one city as a journaled unit: skipped when complete."""
    key = f"city/{spec.id}"
    stage.replace_dir(layout.city_dir(spec.id))
    stage.replace_dir(f"tiles/{spec.id}")
    rec = done.get(key)
    if rec is None:
        city, source = _ingest_with_progress(spec, recipe, progress)
        before = set(stage.records)
        report, tiles_df, blocks_df = _tile_city(stage, city, source, recipe, progress)
        _cache_pixels(stage.path, city)
        del city
        stage.flush()
        payload = journal.record(
            key,
            [stage.records[k] for k in stage.records if k not in before],
            {
                "report": asdict(report),
                "tiles": tiles_df.to_dict("records"),
                "blocks": blocks_df.to_dict("records"),
            },
        )
    else:
        progress.start(f"resuming {spec.id}", 1)
        stage.add_records(rec.files)
        payload = rec.payload
        progress.advance(1)
    report = CityReport(**payload["report"])
    return report, pd.DataFrame(payload["tiles"]), pd.DataFrame(payload["blocks"])


@dataclass(frozen=True)
class BlockJob:
    """What every block unit of one city shares; small and picklable, because a worker
    process (local or on a Dask cluster) reopens the city from ``city_root`` itself."""

    city_root: Path
    city_id: str
    stage_path: Path
    recipe: Recipe
    tile_paths: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class BlockTask:
    """One work unit: the samples (patches, JSON, UAV views, rows) of one block."""

    job: BlockJob
    block: BlockIndex

    @property
    def key(self) -> str:
        return f"sat/{self.job.city_id}/{self.block.name(self.job.city_id)}"


def _pixel_cache(stage_path: Path, city_id: str) -> Path:
    return stage_path / JOURNAL_DIR / "pixels" / city_id


def _cache_pixels(stage_path: Path, city: CityImage) -> None:
    """Leave the city's decoded pixels (BGR), mask and DSM in the stage as raw arrays, so
    every worker maps them read-only (page cache shared, nothing decoded again)."""
    folder = _pixel_cache(stage_path, city.city_id)
    folder.mkdir(parents=True, exist_ok=True)
    arrays = {"bgr": city.bgr, "valid": city.valid, "dsm": city.dsm}
    for name, arr in arrays.items():
        if arr is not None:
            part = folder / f"{name}.npy.part"
            with open(part, "wb") as fh:
                np.save(fh, arr)
            os.replace(part, folder / f"{name}.npy")
    (folder / "complete").touch()


def _open_city(job: BlockJob) -> CityImage:
    """The city of a block job: mapped from the stage's pixel cache when the build left one
    (its georeference still read from the staged GeoTIFF), else decoded from the dataset."""
    folder = _pixel_cache(job.stage_path, job.city_id)
    if job.city_root != job.stage_path or not (folder / "complete").is_file():
        return load_dataset_city(job.city_root, job.city_id, with_dsm=job.recipe.uav is not None)[0]
    record = read_city_record(job.city_root, job.city_id)
    image = job.city_root / record["image"]
    georef = geotiff_georeference(image)

    def load(name: str) -> Any:
        path = folder / f"{name}.npy"
        return np.load(path, mmap_mode="r") if path.is_file() else None

    bgr = load("bgr")
    city = CityImage(job.city_id, bgr[..., ::-1], georef, load("valid"), image, dsm=load("dsm"))
    city.__dict__["bgr"] = bgr  # the cached property, filled with the mapped array
    return city


def _open_context(job: BlockJob) -> tuple[SampleContext, Any]:
    """Open a block job's city and make its sampling context and UAV renderer."""
    city = _open_city(job)
    r = job.recipe
    ctx = SampleContext(
        city=city,
        grid=make_grid(city, r.grid),
        sampling=r.sampling,
        output=r.output,
        nodata=r.nodata,
        camera=r.camera,
        seed=r.seed,
        tile_paths=dict(job.tile_paths),
    )
    uav = None if r.uav is None else _uav_renderer(city, r)
    return ctx, uav


#: The city a worker process has open: its sampling context and UAV renderer.
_BLOCK_CONTEXT: LastOpened[BlockJob, tuple[SampleContext, Any]] = LastOpened(_open_context)


@thread_safe
def run_block_task(task: BlockTask) -> UnitRecord:
    """Run one block unit: render its samples, write its files into the stage, record it in
    the journal; return the record."""
    ctx, uav = _BLOCK_CONTEXT.get(task.job)
    result = render_block(ctx, task.block)
    n_uav = uav.extend_block(result) if uav is not None else 0
    files = write_unit_files(task.job.stage_path, result.files)
    payload = Journal(task.job.stage_path).record(task.key, files, {
        "rows": result.rows, "redraws": result.redraws, "dropped": result.dropped, "uav": n_uav,
    })  # fmt: skip
    return UnitRecord(task.key, tuple(files), payload)


@dataclass
class _CitySampling:
    """One city's block units, handed to the workers and not yet collected."""

    city_id: str
    report: CityReport
    tasks: list[BlockTask]
    records: dict[str, UnitRecord]
    pending: Pending[UnitRecord]


def _start_sampling(
    stage: Stage,
    ex: Executor,
    done: dict[str, UnitRecord],
    city_root: Path,
    city_id: str,
    grid: GridSpec,
    report: CityReport,
    recipe: Recipe,
    tiles: pd.DataFrame | None = None,
) -> _CitySampling:
    """Submit the block units of a city that the journal does not hold yet (``tiles``: the
    city's tiles table, read from the dataset when not given)."""
    if tiles is None:
        tiles = read_table(stage.current(layout.TILES_TABLE))
        tiles = tiles[tiles["city_id"].astype(str) == city_id]
    job = BlockJob(
        city_root=city_root,
        city_id=city_id,
        stage_path=stage.path,
        recipe=recipe,
        tile_paths=tuple(zip(tiles["tile_id"], tiles["path"], strict=True)),
    )
    stage.replace_dir(f"sat/{city_id}")
    stage.replace_dir(f"uav/{city_id}")  # UAV views of the old samples are stale
    tasks = [BlockTask(job, b) for b in grid.blocks()]
    records = {t.key: done[t.key] for t in tasks if t.key in done}
    todo = [t for t in tasks if t.key not in records]
    return _CitySampling(city_id, report, tasks, records, ex.submit(run_block_task, todo))


def _finish_sampling(
    stage: Stage, s: _CitySampling, recipe: Recipe, progress: Progress
) -> tuple[CityReport, pd.DataFrame]:
    """Collect a city's block units (progress as they end); its report, completed with the
    sampling counts, and its metadata rows."""
    per = recipe.sampling.per_block
    progress.start(f"sampling {s.city_id}", len(s.tasks) * per)
    progress.advance(len(s.records) * per)
    for rec in s.pending.results(lambda _i, _r: progress.advance(per)):
        s.records[rec.key] = rec
    report = s.report
    report.blocks = len(s.tasks)
    rows: list[dict[str, Any]] = []
    for t in s.tasks:
        rec = s.records[t.key]
        stage.add_records(rec.files)
        rows.extend(rec.payload["rows"])
        report.redraws += int(rec.payload["redraws"])
        report.dropped += int(rec.payload["dropped"])
        report.uav += int(rec.payload["uav"])
    dsm = s.tasks[0].job.city_root / layout.city_dsm(s.city_id) if s.tasks else None
    report.uav_dsm = recipe.uav is not None and dsm is not None and dsm.is_file()
    report.samples = len(rows)
    if s.tasks:  # when units ran in this process, let the city go
        _BLOCK_CONTEXT.discard(s.tasks[0].job)
    return report, _metadata_frame(rows, recipe)


def _metadata_frame(rows: list[dict[str, Any]], recipe: Recipe) -> pd.DataFrame:
    """metadata.csv rows as a table with the canonical columns."""
    has_uav = recipe.uav is not None
    return pd.DataFrame(rows, columns=list(METADATA_COLUMNS) + ["uav_path"] * has_uav)


def _merge_samples(stage: Stage, frames: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Stage metadata.csv with the rows of the sampled cities replaced, in one write; the
    table as staged."""
    return merge_city_table(stage, layout.METADATA, list(frames), pd.concat(frames.values()))[1]


#: Columns, folders and manifest sections computed from the samples by later commands
#: (split, augment, score, curate): new samples make them stale, so re-sampling removes them.
DERIVED_COLUMNS = (
    "split",
    "weather",
    "weather_params",
    "weather_path",
    "texture",
    "dup_group",
    "flag",
)
DERIVED_DIRS = ("splits", "weather")
DERIVED_SECTIONS = ("split", "augment", "curation", "scores")


def _invalidate_derived(stage: Stage, meta: pd.DataFrame) -> tuple[str, ...]:
    """Drop what split/augment/score/curate derived from the old samples (``meta``: the
    staged metadata.csv); return the columns."""
    stale = tuple(c for c in DERIVED_COLUMNS if c in meta.columns)
    if stale:
        stage.write_text(layout.METADATA, table_to_csv(meta.drop(columns=list(stale))))
        for folder in DERIVED_DIRS:
            stage.replace_dir(folder)
    return stale


def _uav_renderer(city: CityImage, recipe: Recipe) -> Any:
    """The UAV view renderer of a city (recipes with a ``uav`` section)."""
    from bearing_data.uav.dataset import UavRenderer

    assert recipe.uav is not None
    return UavRenderer(
        city,
        recipe.uav,
        recipe.sampling.patch_size,
        recipe.seed,
        recipe.output.image_format,
        recipe.output.jpeg_quality,
        layout.city_dsm(city.city_id) if city.dsm is not None else None,
    )


def _table_counts(stage: Stage, known: dict[str, int]) -> dict[str, int]:
    """Row counts of the dataset's tables as the stage leaves them, for the manifest; those
    in ``known`` (by file name) are not read again."""
    counts = {}
    for name in (layout.TILES_TABLE, layout.BLOCKS_TABLE, layout.METADATA):
        if name in known:
            counts[name.removesuffix(".csv")] = known[name]
            continue
        p = stage.current(name)
        if p.is_file():
            counts[name.removesuffix(".csv")] = len(read_table(p))
    return counts


def _manifest_sections(
    recipe: Recipe,
    reports: list[CityReport],
    stage: Stage,
    counts: dict[str, int] | None = None,
) -> dict[str, Any]:
    """The manifest sections a build or step writes (``counts``: the tables' row counts, read
    from the tables when not given)."""
    if counts is None:
        counts = _table_counts(stage, {})
    resolved = recipe.to_dict()
    previous = read_manifest(stage.root).get("recipe", {}).get("cities", [])
    new_ids = {c["id"] for c in resolved["cities"]}
    resolved["cities"] = [c for c in previous if c["id"] not in new_ids] + resolved["cities"]
    uav: dict[str, Any] = {}
    if recipe.uav is not None and any(r.samples for r in reports):
        from bearing_data.uav.dataset import manifest_section, spec_record

        resolved["uav"] = spec_record(recipe.uav)
        uav["uav"] = manifest_section(recipe.uav, {
            r.city_id: {"rendered": r.uav, "captured": 0, "dsm": r.uav_dsm} for r in reports
        })  # fmt: skip
    return {
        **uav,
        "recipe": resolved,
        "seeds": {"root_seed": recipe.seed, "block_seed": SEED_DERIVATION},
        "counts": counts,
        "cities": {
            r.city_id: {
                "width": r.width,
                "height": r.height,
                **({"tiles": r.tiles, "blocks": r.blocks} if r.tiles else {}),
                **(
                    {"samples": r.samples, "redraws": r.redraws, "dropped": r.dropped}
                    if r.samples or r.dropped
                    else {}
                ),
            }
            for r in reports
        },
    }


def tile_into(recipe: Recipe, root: Path, progress: Progress | None = None) -> BuildReport:
    """Ingest and tile every city of ``recipe`` into the dataset at ``root`` (created if new)."""
    progress = progress or NULL_PROGRESS
    if (root / layout.MANIFEST).is_file():
        old = dataset_recipe(root)
        if (old.grid, old.output) != (recipe.grid, recipe.output):
            raise ParameterError(
                f"dataset '{root}' was tiled with tile size {old.grid.tile_size}, stride "
                f"{old.grid.stride_tiles} and {old.output.image_format} images, not tile size "
                f"{recipe.grid.tile_size}, stride {recipe.grid.stride_tiles} and "
                f"{recipe.output.image_format}",
                "tile new cities with the same settings, or use a new --out",
            )
        recipe = replace(recipe, seed=old.seed, sampling=old.sampling)
    t0 = time.perf_counter()
    report = BuildReport(root)
    with staged(root) as stage:
        for spec in recipe.cities:
            city, source = _ingest_with_progress(spec, recipe, progress)
            creport, tiles_df, blocks_df = _tile_city(stage, city, source, recipe, progress)
            merge_city_table(stage, layout.TILES_TABLE, city.city_id, tiles_df)
            merge_city_table(stage, layout.BLOCKS_TABLE, city.city_id, blocks_df)
            report.cities.append(creport)
        update_manifest(stage, _manifest_sections(recipe, report.cities, stage))
    report.seconds = time.perf_counter() - t0
    return report


def _job_key(command: str, **inputs: Any) -> str:
    """Name of a command's resumable stage: the same command on the same inputs finds it."""
    text = json.dumps({"command": command, "version": __version__, **inputs}, sort_keys=True,
                      default=str)  # fmt: skip
    return f"{command}-{hashlib.sha256(text.encode()).hexdigest()[:20]}"


def _file_state(path: Path | None) -> list[int] | None:
    """Size and modification time of an input file (a changed input is a different job)."""
    if path is None or not path.is_file():
        return None
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def _completed_report(root: Path, seconds: float) -> BuildReport:
    """The report of a run whose interrupted commit was just finished (from the manifest)."""
    report = BuildReport(root, seconds=seconds, resumed_commit=True)
    for cid, c in read_manifest(root).get("cities", {}).items():
        report.cities.append(CityReport(
            cid, int(c.get("width", 0)), int(c.get("height", 0)), int(c.get("tiles", 0)),
            int(c.get("blocks", 0)), int(c.get("samples", 0)), int(c.get("redraws", 0)),
            int(c.get("dropped", 0)),
        ))  # fmt: skip
    return report


def _resume(stage: Stage) -> tuple[Journal, dict[str, UnitRecord]]:
    """The stage's journal and its complete units; on a resumed stage, everything else that
    an interrupted run left (orphans, half-written files, tables) is removed first."""
    journal = Journal(stage.path)
    if not stage.resumed:
        return journal, {}
    done = journal.completed()
    journal.prune(done.values())
    return journal, done


def sample_dataset(
    root: Path,
    *,
    per_block: int | None = None,
    seed: int | None = None,
    patch_size: int | None = None,
    cities: list[str] | None = None,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
) -> BuildReport:
    """Draw poses and write satellite-view samples for the tiled cities of a dataset.

    Blocks are work units run by ``scheduler`` (default: in this process); an interrupted run
    resumes where it stopped when called again with the same arguments.
    """
    if per_block is not None and per_block <= 0:
        raise ParameterError(f"--per-block is {per_block}", "give a whole number of at least 1")
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "run 'bearing-data tile CITY --out DATASET' first",
        )
    progress = progress or NULL_PROGRESS
    recipe = dataset_recipe(root)
    sampling = replace(
        recipe.sampling,
        per_block=recipe.sampling.per_block if per_block is None else per_block,
        patch_size=recipe.sampling.patch_size if patch_size is None else patch_size,
    )
    if sampling.patch_size > 2 * recipe.grid.tile_size or sampling.patch_size < 16:
        raise ParameterError(
            f"--patch-size {sampling.patch_size} must be between 16 and a block "
            f"({2 * recipe.grid.tile_size} px)"
        )
    recipe = replace(recipe, sampling=sampling, seed=recipe.seed if seed is None else seed)
    ids = city_ids(root)
    if not ids:
        raise DatasetError(
            f"dataset '{root}' has no tiled city",
            "run 'bearing-data tile CITY --out DATASET' first",
        )
    chosen = cities or ids
    for cid in chosen:
        if cid not in ids:
            raise ParameterError(f"dataset has no city '{cid}'", f"choose from {', '.join(ids)}")
    t0 = time.perf_counter()
    key = _job_key("sample", recipe=recipe.to_dict(), cities=chosen,
                   manifest=hash_file(root / layout.MANIFEST))  # fmt: skip
    if finish_interrupted(root, key):
        return _completed_report(root, time.perf_counter() - t0)
    report = BuildReport(root)
    with staged(root, resume_key=key) as stage, executor(scheduler) as ex:
        ex.warm_up(__name__)
        _, done = _resume(stage)
        report.resumed_units = len(done)
        started = []
        for cid in chosen:
            width, height = dataset_city_size(root, cid)
            grid = grid_for(width, height, recipe.grid)
            creport = CityReport(cid, width, height)
            started.append(_start_sampling(stage, ex, done, root, cid, grid, creport, recipe))
        frames = {}
        for s in started:
            creport, frames[s.city_id] = _finish_sampling(stage, s, recipe, progress)
            report.cities.append(creport)
        meta = _merge_samples(stage, frames)
        report.invalidated = _invalidate_derived(stage, meta)
        counts = _table_counts(stage, {layout.METADATA: len(meta)})
        update_manifest(
            stage,
            _manifest_sections(recipe, report.cities, stage, counts),
            drop=frozenset(DERIVED_SECTIONS) if report.invalidated else frozenset(),
        )
    report.seconds = time.perf_counter() - t0
    return report


def build(
    recipe: Recipe,
    root: Path,
    *,
    overwrite: bool = False,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
) -> BuildReport:
    """Build a whole dataset from a recipe into ``root``, which must be new or empty.

    Each city (ingest + tiles) and each block (samples) is a work unit: blocks run on
    ``scheduler`` (default: in this process), and every finished unit is journaled, so the
    same call after an interruption (Ctrl-C, a kill, power loss) redoes only the rest and
    ends with the same bytes as an uninterrupted build.
    """
    progress = progress or NULL_PROGRESS
    if root.exists() and not root.is_dir():
        raise OutputPathError(f"output path '{root}' is a file, not a folder", "choose a folder")
    t0 = time.perf_counter()
    inputs = [[_file_state(c.image), _file_state(c.dsm)] for c in recipe.cities]
    key = _job_key("build", recipe=recipe.to_dict(), inputs=inputs, overwrite=overwrite)
    if finish_interrupted(root, key):
        return _completed_report(root, time.perf_counter() - t0)
    content = [p for p in root.iterdir() if not is_stage(p)] if root.is_dir() else []
    if content:
        if not overwrite:
            raise OutputPathError(
                f"output folder '{root}' is not empty",
                "choose a new folder or pass --overwrite to replace its contents",
            )
        if not (root / layout.MANIFEST).is_file():
            raise OutputPathError(
                f"refusing to overwrite '{root}': it is not a bearing-data dataset",
                "choose a new folder",
            )
    report = BuildReport(root)
    with staged(root, resume_key=key) as stage, executor(scheduler) as ex:
        ex.warm_up(__name__)
        journal, done = _resume(stage)
        report.resumed_units = len(done)
        for old in content:
            if old.is_dir():
                stage.replace_dir(old.name)
        # Pipelined: while the workers sample city k, this process ingests and tiles k + 1
        # and formats k - 1's rows. A build writes its tables afresh, each once.
        previous: _CitySampling | None = None
        tables: dict[str, dict[str, pd.DataFrame]] = {layout.TILES_TABLE: {},
                                                       layout.BLOCKS_TABLE: {}}  # fmt: skip
        samples: dict[str, tuple[int, str]] = {}
        for spec in recipe.cities:
            creport, tiles_df, blocks_df = _city_unit(stage, journal, done, spec, recipe, progress)
            tables[layout.TILES_TABLE][spec.id] = tiles_df
            tables[layout.BLOCKS_TABLE][spec.id] = blocks_df
            grid = grid_for(creport.width, creport.height, recipe.grid)
            sampling = _start_sampling(
                stage, ex, done, stage.path, spec.id, grid, creport, recipe, tiles_df
            )
            if previous is not None:
                _collect(stage, previous, recipe, progress, report, samples)
            previous = sampling
        if previous is not None:
            _collect(stage, previous, recipe, progress, report, samples)
        counts: dict[str, int] = {}
        for name, frames in tables.items():
            table = sort_table(name, pd.concat([frames[k] for k in sorted(frames)]))
            stage.write_text(name, table_to_csv(table))
            counts[name.removesuffix(".csv")] = len(table)
        header = table_to_csv(_metadata_frame([], recipe)).strip() + "\n"
        stage.write_text(layout.METADATA, header + "".join(samples[k][1] for k in sorted(samples)))
        counts[layout.METADATA.removesuffix(".csv")] = sum(n for n, _ in samples.values())
        update_manifest(stage, _manifest_sections(recipe, report.cities, stage, counts))
    if overwrite:
        _remove_unlisted(root)
    report.seconds = time.perf_counter() - t0
    return report


def _collect(
    stage: Stage,
    sampling: _CitySampling,
    recipe: Recipe,
    progress: Progress,
    report: BuildReport,
    samples: dict[str, tuple[int, str]],
) -> None:
    """Finish one city of a build: its metadata rows as CSV lines (row count, text) into
    ``samples``, its completed report into ``report``."""
    creport, frame = _finish_sampling(stage, sampling, recipe, progress)
    frame = sort_table(layout.METADATA, frame)
    samples[creport.city_id] = (len(frame), table_to_csv(frame, header=False) if len(frame) else "")
    report.cities.append(creport)


def _remove_unlisted(root: Path) -> None:
    """After an overwrite, delete top-level files the new manifest does not list."""
    listed = {p.split("/", 1)[0] for p in read_manifest(root).get("files", {})}
    listed.add(layout.MANIFEST)
    for p in root.iterdir():
        if p.name not in listed and not is_stage(p):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
