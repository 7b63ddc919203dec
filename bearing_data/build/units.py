"""Work units of a build, each journaled so an interrupted run redoes only the rest, each run
on any worker: a city (ingest and tiles, :class:`CityTask`, :func:`run_city_task`) and a
block's samples (:class:`BlockTask`, :func:`run_block_task`); the city pixel cache the
workers map, the city a worker keeps open between the blocks of one city, and the submission
and collection of the units.
"""

from __future__ import annotations

import ctypes
import itertools
import json
import multiprocessing
import os
import sys
from collections.abc import Iterator
from contextlib import suppress
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.build.ingest import ingest_city
from bearing_data.build.records import metadata_columns, metadata_frame
from bearing_data.build.reports import CityReport
from bearing_data.build.sampling import BlockResult, GivenPose, SampleContext, render_block
from bearing_data.build.tiling import make_grid, tile_step
from bearing_data.dataset import load_dataset_city, read_city_record, update_sample_json
from bearing_data.geometry import BlockIndex, GridSpec
from bearing_data.io.codecs import atomic_path, write_array
from bearing_data.io.journal import Journal, UnitRecord, write_unit_files
from bearing_data.io.staging import JOURNAL_DIR, Stage
from bearing_data.io.tables import read_table, rows_csv, rows_from_csv, sort_table, table_to_csv
from bearing_data.parallel import Executor, LastOpened, Pending, Scheduler, thread_safe
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.recipes import CitySpec, Recipe
from bearing_data.scheduler import THREADS_ENV
from bearing_data.sources.city import GDAL_THREADS, CityImage, QueryImage, geotiff_georeference
from bearing_data.uav.dataset import UavRenderer

__all__ = [
    "BlockJob",
    "BlockTask",
    "CityRows",
    "CitySampling",
    "CityTask",
    "add_uav_views",
    "cache_pixels",
    "city_units",
    "finish_sampling",
    "gdal_threads",
    "run_block_task",
    "run_city_task",
    "start_sampling",
]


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
    #: The block's given poses (``sample --poses``); None: draw them.
    poses: tuple[GivenPose, ...] | None = None

    @property
    def key(self) -> str:
        return f"sat/{self.job.city_id}/{self.block.name(self.job.city_id)}"


def _pixel_cache(stage_path: Path, city_id: str) -> Path:
    return stage_path / JOURNAL_DIR / "pixels" / city_id


def cache_pixels(stage_path: Path, city: CityImage) -> None:
    """Leave the city's decoded pixels (BGR), mask and DSM in the stage as raw arrays, so
    every worker maps them read-only (page cache shared, nothing decoded again)."""
    folder = _pixel_cache(stage_path, city.city_id)
    folder.mkdir(parents=True, exist_ok=True)
    q = city.query
    arrays = {"bgr": city.bgr, "valid": city.valid, "dsm": city.dsm,
              "query_bgr": None if q is None else q.bgr,
              "query_valid": None if q is None else q.valid,
              "query_dsm": None if q is None else q.dsm}  # fmt: skip
    for name, arr in arrays.items():
        if arr is not None:
            with atomic_path(folder / f"{name}.npy") as part:
                write_array(part, arr)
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

    bgr, query_bgr = load("bgr"), load("query_bgr")
    query = None
    if query_bgr is not None:
        query = QueryImage(query_bgr[..., ::-1], load("query_valid"), record["query"],
                           dsm=load("query_dsm"))  # fmt: skip
        query.__dict__["bgr"] = query_bgr
    city = CityImage(job.city_id, bgr[..., ::-1], georef, load("valid"), image, dsm=load("dsm"),
                     query=query)  # fmt: skip
    city.__dict__["bgr"] = bgr  # the cached property, filled with the mapped array
    return city


def _uav_renderer(city: CityImage, recipe: Recipe) -> UavRenderer:
    """The UAV view renderer of a city (recipes with a ``uav`` section)."""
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


def _open_context(job: BlockJob) -> tuple[SampleContext, UavRenderer | None]:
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
_BLOCK_CONTEXT: LastOpened[BlockJob, tuple[SampleContext, UavRenderer | None]] = LastOpened(
    _open_context
)


def add_uav_views(renderer: UavRenderer, result: BlockResult) -> int:
    """Render the UVPs of a freshly sampled block in place: UVP files added, JSON files
    extended with their ``uav`` object, rows given ``uav_path``. Returns the UVP count."""
    paths: dict[str, str] = {}
    files: list[tuple[str, bytes]] = []
    for rel, data in result.files:
        if not rel.endswith(".json"):
            files.append((rel, data))
            continue
        record = json.loads(data)
        if not renderer.wanted(record):
            files.append((rel, data))
            continue
        img, uav = renderer.render(record)
        files.append((rel, update_sample_json(record, "uav", uav)))
        files.append((uav["image_path"], renderer.encode(img)))
        paths[str(record["sample_id"])] = uav["image_path"]
    result.files = files
    for row in result.rows:
        row["uav_path"] = paths.get(str(row["sample_id"]), "")
    return len(paths)


@thread_safe
def run_block_task(task: BlockTask) -> UnitRecord:
    """Run one block unit: render its samples, write its files into the stage, record it in
    the journal; return the record."""
    ctx, uav = _BLOCK_CONTEXT.get(task.job)
    result = render_block(ctx, task.block, task.poses)
    n_uav = add_uav_views(uav, result) if uav is not None else 0
    files = write_unit_files(task.job.stage_path, result.files)
    recipe = task.job.recipe
    lines = rows_csv(result.rows, metadata_columns(recipe.uav is not None, recipe.has_query))
    rows: dict[str, Any] = (
        {"rows": result.rows} if lines is None else {"csv": lines[0], "kinds": lines[1]}
    )  # lines: no 100 dicts for the journal to encode and decode, nor a table for the driver
    payload = Journal(task.job.stage_path).record(task.key, files, {
        **rows, "redraws": result.redraws, "dropped": result.dropped, "uav": n_uav,
    })  # fmt: skip
    return UnitRecord(task.key, tuple(files), payload)


@dataclass(frozen=True)
class CityTask:
    """One work unit: a city ingested (or synthesised) and tiled into the stage, its pixels
    cached for the block units. Small and picklable: a worker reads the sources itself."""

    spec: CitySpec
    recipe: Recipe
    stage_root: Path
    stage_path: Path
    #: ``GDAL_NUM_THREADS`` of its reads and warps (:func:`gdal_threads`).
    gdal_threads: str = "ALL_CPUS"

    @property
    def key(self) -> str:
        return f"city/{self.spec.id}"


def gdal_threads(scheduler: Scheduler) -> str:
    """GDAL's threads for a city unit: one on a worker of a pool or cluster (the workers are
    the parallelism, as for OpenCV), else the threads asked for (``Scheduler.threads``,
    ``$BEARING_DATA_THREADS``), else every core."""
    if scheduler.kind == "dask" or scheduler.n_workers > 1:
        return "1"
    asked = scheduler.threads or os.environ.get(THREADS_ENV, "").strip()
    return str(scheduler.lanes) if asked else "ALL_CPUS"


def run_city_task(task: CityTask) -> UnitRecord:
    """Run one city unit: ingest and tile the city into the stage, cache its pixels, record it
    in the journal; return the record (payload: its report, tiles and blocks rows)."""
    if multiprocessing.parent_process() is not None:  # a worker: its last blocks' city goes
        _BLOCK_CONTEXT.clear()
    stage = Stage(root=task.stage_root, path=task.stage_path)
    token = GDAL_THREADS.set(task.gdal_threads)
    try:
        city, source = ingest_city(task.spec, task.recipe)
    finally:
        GDAL_THREADS.reset(token)
    report, tiles_df, blocks_df = tile_step(stage, city, source, task.recipe, NULL_PROGRESS)
    cache_pixels(task.stage_path, city)
    del city
    _trim_heap()
    files = tuple(stage.records.values())
    payload = Journal(task.stage_path).record(task.key, files, {
        "report": asdict(report),
        "tiles": tiles_df.to_dict("records"),
        "blocks": blocks_df.to_dict("records"),
    })  # fmt: skip
    return UnitRecord(task.key, files, payload)


def _trim_heap() -> None:
    """Give the heap a city unit freed back to the system (glibc keeps it): a worker that
    goes on to block units then holds no city-sized slack while another worker ingests
    (a 4096 px city: 80 MB less per worker)."""
    if sys.platform.startswith("linux"):
        with suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)


def city_units(
    stage: Stage,
    ex: Executor,
    done: dict[str, UnitRecord],
    recipe: Recipe,
    progress: Progress,
) -> Iterator[tuple[CityReport, pd.DataFrame, pd.DataFrame]]:
    """Every city of ``recipe`` ingested and tiled by city units on the executor's workers
    (those the journal holds are taken from it): each city's report, tiles and blocks as soon
    as its unit ends, so the caller submits the city's block units before the next city unit
    is handed over (:meth:`Executor.stream`)."""
    progress.start(f"ingesting and tiling {len(recipe.cities)} cities", len(recipe.cities))
    todo = []
    for spec in recipe.cities:
        stage.replace_dir(layout.city_dir(spec.id))
        stage.replace_dir(f"tiles/{spec.id}")
        task = CityTask(spec, recipe, stage.root, stage.path, gdal_threads(ex.scheduler))
        if task.key not in done:
            todo.append(task)
    resumed = (done[f"city/{s.id}"] for s in recipe.cities if f"city/{s.id}" in done)
    fresh = (rec for _, rec in ex.stream(run_city_task, todo))
    for rec in itertools.chain(resumed, fresh):
        stage.add_records(rec.files)
        progress.advance(1)
        payload = rec.payload
        report = CityReport(**payload["report"])
        yield report, pd.DataFrame(payload["tiles"]), pd.DataFrame(payload["blocks"])


@dataclass
class CitySampling:
    """One city's block units, handed to the workers and not yet collected."""

    city_id: str
    report: CityReport
    tasks: list[BlockTask]
    records: dict[str, UnitRecord]
    pending: Pending[UnitRecord]


def start_sampling(
    stage: Stage,
    ex: Executor,
    done: dict[str, UnitRecord],
    city_root: Path,
    city_id: str,
    grid: GridSpec,
    report: CityReport,
    recipe: Recipe,
    tiles: pd.DataFrame | None = None,
    poses: dict[BlockIndex, tuple[GivenPose, ...]] | None = None,
) -> CitySampling:
    """Submit the block units of a city that the journal does not hold yet (``tiles``: the
    city's tiles table, read from the dataset when not given; ``poses``: the given poses of
    each block, and then only blocks with poses are units)."""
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
    query_dir = f"{layout.QUERY_DIR}/{city_id}"
    if recipe.has_query or (stage.root / query_dir).is_dir():  # else no empty query/ folder
        stage.replace_dir(query_dir)
    if poses is None:
        tasks = [BlockTask(job, b) for b in grid.blocks()]
    else:
        tasks = [BlockTask(job, b, poses[b]) for b in grid.blocks() if b in poses]
    report.blocks = len(grid.blocks())
    records = {t.key: done[t.key] for t in tasks if t.key in done}
    todo = [t for t in tasks if t.key not in records]
    return CitySampling(city_id, report, tasks, records, ex.submit(run_block_task, todo))


def finish_sampling(
    stage: Stage, s: CitySampling, recipe: Recipe, progress: Progress
) -> tuple[CityReport, CityRows]:
    """Collect a city's block units (progress as they end); its report, completed with the
    sampling counts, and its metadata rows."""
    per = recipe.sampling.per_block
    weight = {t.key: per if t.poses is None else len(t.poses) for t in s.tasks}
    progress.start(f"sampling {s.city_id}", sum(weight.values()))
    progress.advance(sum(weight[k] for k in s.records))
    for rec in s.pending.results(lambda _i, r: progress.advance(weight[r.key])):
        s.records[rec.key] = rec
    report = s.report
    rows = CityRows(recipe.uav is not None, recipe.has_query)
    for t in sorted(s.tasks, key=lambda t: (t.block.block_y, t.block.block_x)):
        rec = s.records[t.key]
        stage.add_records(rec.files)
        rows.add(rec.payload)
        report.redraws += int(rec.payload["redraws"])
        report.dropped += int(rec.payload["dropped"])
        report.uav += int(rec.payload["uav"])
    dsm = s.tasks[0].job.city_root / layout.city_dsm(s.city_id) if s.tasks else None
    report.uav_dsm = recipe.uav is not None and dsm is not None and dsm.is_file()
    report.samples = rows.n
    if s.tasks:  # when units ran in this process, let the city go
        _BLOCK_CONTEXT.discard(s.tasks[0].job)
    return report, rows


@dataclass
class CityRows:
    """A city's metadata.csv rows as its block units sent them, in block order: CSV lines
    (:func:`~bearing_data.io.tables.rows_csv`) or rows (a unit whose rows it could not
    write, or one journaled by an older version)."""

    has_uav: bool
    has_query: bool
    parts: list[tuple[str, str] | list[dict[str, Any]]] = field(default_factory=list)
    n: int = 0

    @property
    def columns(self) -> list[str]:
        return metadata_columns(self.has_uav, self.has_query)

    def add(self, payload: dict[str, Any]) -> None:
        if "csv" in payload:
            text, kinds = str(payload["csv"]), str(payload["kinds"])
            self.parts.append((text, kinds))
            self.n += text.count("\n")
        else:
            self.parts.append(list(payload["rows"]))
            self.n += len(payload["rows"])

    def csv_lines(self) -> str:
        """The city's rows as metadata.csv lines in table order (no header): the units' lines
        joined when all came as lines of the same kinds, else the table's."""
        lines = [p for p in self.parts if isinstance(p, tuple)]
        if len(lines) == len(self.parts) and len({kinds for _, kinds in lines}) == 1:
            return "".join(text for text, _ in lines)
        frame = sort_table(layout.METADATA, self.frame())
        return table_to_csv(frame, header=False) if len(frame) else ""

    def frame(self) -> pd.DataFrame:
        """The city's rows as a table (:func:`~bearing_data.build.records.metadata_frame`)."""
        rows: list[dict[str, Any]] = []
        for p in self.parts:
            rows.extend(rows_from_csv(p[0], self.columns, p[1]) if isinstance(p, tuple) else p)
        return metadata_frame(rows, has_uav=self.has_uav, has_query=self.has_query)
