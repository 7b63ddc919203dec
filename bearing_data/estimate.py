"""Pre-flight estimates: the files, bytes on disk and peak memory of ``build``, ``sample``,
``render``, ``augment`` and ``publish``, from the recipe, the grid and the dataset's tables
(no pixel is read, nothing is synthesised), and the check that refuses a step too large for
the machine before it writes anything.

Every step calls its ``estimate_*`` function and then :func:`preflight` before its first
write: a step whose estimate exceeds the free disk (of the output's nearest existing folder),
the available memory (``MemAvailable`` of ``/proc/meminfo``) or :data:`MAX_FILES` files is
refused with one line naming the numbers, unless ``SizeCheck(force=True)`` (``--force-size``);
``SizeCheck(dry_run=True)`` (``--dry-run``) stops the step there, with the estimate.

The per-file sizes and memory factors below were measured on the demo (``recipes/demo.yaml``:
one synthetic 2048 px city at 0.25 m/px, 256 px tiles and patches, JPEG quality 95) and small
synthetic builds; ``python benchmarks/preflight_estimate.py --calibrate`` prints every one of
them again, and ``python benchmarks/preflight_estimate.py`` compares the estimates with what
the demo build, render, augment and publish write and use.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from PIL import Image, UnidentifiedImageError
from rasterio.errors import RasterioError

from bearing_data.errors import BearingDataError, TooLargeError, format_bytes, free_bytes
from bearing_data.parallel import Scheduler
from bearing_data.recipes import CitySpec, Recipe
from bearing_data.sources.city import RASTER_SUFFIXES, fit_window
from bearing_data.sources.grid import target_grid
from bearing_data.sources.warp import open_raster, source_extent

__all__ = [
    "MAX_FILES",
    "CityPlan",
    "Estimate",
    "SizeCheck",
    "available_memory",
    "estimate_augment",
    "estimate_build",
    "estimate_publish",
    "estimate_render",
    "estimate_sample",
    "image_bytes",
    "preflight",
    "recipe_cities",
]

#: More files than this in one step is refused (a typo, or a file system's inode budget).
MAX_FILES = 10_000_000
MB = 1_000_000

# ---- bytes on disk (calibrate: the demo's files; `--calibrate` re-measures each) -----------
#: JPEG bytes per pixel by quality: the demo city's 64 tiles (its rsi.tif) encoded with
#: io.codecs.encode_image (q95: 28,798 B per 256 px tile; the demo's patches 25,918 B, its
#: UAV views 26,641 B, so patches and views are estimated 8-11 % high).
JPEG_BYTES_PER_PX: tuple[tuple[int, float], ...] = (
    (1, 0.05), (50, 0.124), (75, 0.182), (85, 0.243), (90, 0.306), (95, 0.439), (100, 0.851),
)  # fmt: skip
#: PNG bytes per pixel: the same 64 tiles as PNG (101,417 B per tile).
PNG_BYTES_PER_PX = 1.55
#: A sample JSON without a ``uav`` object (demo: 3,920 of them, mean 1,674 B).
SAMPLE_JSON_BYTES = 1_700
#: What a ``uav`` object adds to a sample JSON (demo: 980 with one, mean 3,454 B).
UAV_JSON_BYTES = 1_800
#: What a ``weather`` object adds (augment --split all of a 900-sample build: mean +234 B).
WEATHER_JSON_BYTES = 300
#: A metadata.csv row (demo: 3,113,817 B for 4,900 rows); augment's weather columns add 150 B.
METADATA_ROW_BYTES = 640
WEATHER_ROW_BYTES = 150
TILE_ROW_BYTES = 260  # demo tiles.csv: 16,432 B for 64 rows
BLOCK_ROW_BYTES = 125  # demo blocks.csv: 6,096 B for 49 rows
MANIFEST_BYTES_PER_FILE = 165  # demo manifest.json: 1,762,555 B listing 10,850 files
CITY_JSON_BYTES = 3_500  # city.json + rsi.json (demo: 2,525 + 711 B)
#: Deflate GeoTIFF bytes per pixel (write_geotiff): the demo's rsi.tif is 0.54 x 3 B/px; a
#: real DSM compresses far less than the synthetic one (0.04 x 4 B/px), so half of 4 B/px.
CITY_IMAGE_BYTES_PER_PX = 0.55 * 3
DSM_BYTES_PER_PX = 0.5 * 4
#: Augmented image bytes over its source's, per condition (augment --split all, 900 patches).
WEATHER_FACTOR: dict[str, float] = {"fog": 0.64, "illumination": 0.97, "snow": 1.31, "rain": 1.42}
CARD_BYTES = 20_000  # publish's README.md (demo-sized datasets: 11.5 kB)

# ---- memory (max RSS measured with /usr/bin/time -v; `--calibrate` re-measures) -------------
#: One bearing-data process with its imports and tables of a small build (512 px city, one
#: block of 400 samples, --workers 1: 243 MB). A spawned worker process with its imports: 170
#: MB, fitted to the demo build with 2 workers (benchmarks/preflight_estimate.py: 784 MB peak
#: RSS summed over the process tree; 97 MB is a bare ``import bearing_data`` + synth).
BASE_MEMORY = 250 * MB
WORKER_MEMORY = 170 * MB
#: augment imports albumentations (augment --split all of 900 patches, --workers 1: 436 MB;
#: the demo's with 2 workers: 1,125 MB summed, so 300 MB per worker process).
AUGMENT_BASE_MEMORY = 450 * MB
AUGMENT_WORKER_MEMORY = 300 * MB
#: publish validates the dataset and imports pyarrow (publish --dry-run of 900 rows,
#: --workers 1: 272 MB; the demo's with 2 workers: 808 MB summed, so 250 MB per worker).
PUBLISH_BASE_MEMORY = 300 * MB
PUBLISH_WORKER_MEMORY = 250 * MB
#: A synthesised city, RGB + DSM + its BGR copy + the generator's fields: 30.2 B/px at 4096 px
#: over the import baseline; a city read from a GeoTIFF with its DSM: 19.5 B/px (2048 px).
SYNTH_BYTES_PER_PX = 30.0
CITY_BYTES_PER_PX = 20.0
#: A sample of a block in flight (patch, JSON and row, held until the block is written):
#: 41.7 kB per sample at 256 px, q95 (one block of 400 vs 3,200 samples) = 1.5 x its files.
IN_FLIGHT_FACTOR = 1.5
#: A finished sample the main process keeps (row, journal payload, manifest record): 10 kB
#: (9 blocks x 100 vs x 800 samples). A row of a metadata table read back: 3 kB.
COLLECTED_SAMPLE_BYTES = 10_000
TABLE_ROW_MEMORY = 3_000


@dataclass(frozen=True)
class SizeCheck:
    """What the pre-flight check does: ``force`` goes ahead whatever the estimate
    (``--force-size``); ``dry_run`` stops the step after the estimate (``--dry-run``)."""

    force: bool = False
    dry_run: bool = False


@dataclass(frozen=True)
class Estimate:
    """What a step is expected to write and use: ``files``, ``bytes`` left on disk,
    ``scratch`` bytes on disk only while it runs, and its peak ``memory``."""

    step: str
    files: int
    bytes: int
    memory: int
    scratch: int = 0
    detail: str = ""

    def line(self) -> str:
        """The estimate in one line, for people."""
        scratch = f" (+{format_bytes(self.scratch)} scratch while it runs)" if self.scratch else ""
        detail = f" ({self.detail})" if self.detail else ""
        return (
            f"{self.step} would write {self.files:,} files, {format_bytes(self.bytes)} on disk"
            f"{scratch}, and need {format_bytes(self.memory)} of memory{detail}"
        )


@dataclass(frozen=True)
class CityPlan:
    """A city's size and grid as the estimate sees it: from the recipe and file headers."""

    city_id: str
    width: int
    height: int
    tile_size: int
    stride_tiles: int = 1
    synthetic: bool = False
    dsm: bool = False

    @property
    def pixels(self) -> int:
        return self.width * self.height

    @property
    def tiles(self) -> int:
        return (self.width // self.tile_size) * (self.height // self.tile_size)

    @property
    def blocks(self) -> int:
        cols, rows = self.width // self.tile_size, self.height // self.tile_size
        if cols < 2 or rows < 2:
            return 0
        return ((cols - 2) // self.stride_tiles + 1) * ((rows - 2) // self.stride_tiles + 1)


def image_bytes(pixels: int, image_format: str, quality: int = 95) -> int:
    """Expected bytes of an encoded image of ``pixels`` pixels (JPEG by quality, or PNG)."""
    if image_format == "png":
        return int(pixels * PNG_BYTES_PER_PX)
    q = min(max(quality, 1), 100)
    lo = max(p for p in JPEG_BYTES_PER_PX if p[0] <= q)
    hi = min(p for p in JPEG_BYTES_PER_PX if p[0] >= q)
    per_px = lo[1] if hi[0] == lo[0] else lo[1] + (hi[1] - lo[1]) * (q - lo[0]) / (hi[0] - lo[0])
    return int(pixels * per_px)


def _file_size(spec: CitySpec, recipe: Recipe) -> tuple[int, int]:
    """Width and height a file city will have, from headers (its grid when warped)."""
    tile = recipe.grid.tile_size
    if spec.warp is not None:
        extent = source_extent(spec.images or (spec.image,))[0]  # type: ignore[arg-type]
        grid = target_grid(spec.warp.grid, extent, tile)
        return grid.width, grid.height
    assert spec.image is not None
    if spec.image.suffix.lower() in RASTER_SUFFIXES:
        with open_raster(spec.image) as ds:  # quiet about a missing georeference: ingest says it
            w, h = ds.width, ds.height
    else:
        with Image.open(spec.image) as im:  # the header only: nothing is decoded
            w, h = im.size
    _, _, w, h = fit_window(w, h, tile, recipe.fit, spec.image)
    return w, h


def recipe_cities(recipe: Recipe) -> tuple[list[CityPlan], list[str]]:
    """The plans of a recipe's cities, and the ids of those whose size cannot be known from
    their headers (a missing or unreadable file: the build itself says what is wrong)."""
    plans: list[CityPlan] = []
    unknown: list[str] = []
    grid = recipe.grid
    for spec in recipe.cities:
        if spec.synthetic is not None:
            size = spec.synthetic.size
            plans.append(CityPlan(spec.id, size, size, grid.tile_size, grid.stride_tiles,
                                  synthetic=True, dsm=True))  # fmt: skip
            continue
        try:
            w, h = _file_size(spec, recipe)
        except (BearingDataError, OSError, RasterioError, UnidentifiedImageError, ValueError):
            unknown.append(spec.id)
            continue
        plans.append(CityPlan(spec.id, w, h, grid.tile_size, grid.stride_tiles,
                              dsm=spec.dsm is not None))  # fmt: skip
    return plans, unknown


def _lanes(scheduler: Scheduler | None) -> tuple[int, int, str]:
    """Units running at once on this machine, worker processes here besides this one, and
    the workers in words. A Dask cluster's workers (``address``) use their own machines'
    memory, which is not counted (or checked) here."""
    s = scheduler or Scheduler(workers=1)
    if s.kind == "dask" and s.address is not None:
        return 0, 0, f"workers on the Dask cluster at {s.address}, their memory not counted"
    processes = s.n_workers if (s.kind == "dask" or s.n_workers > 1) else 0
    return max(1, s.n_workers * s.lanes), processes, _plural(max(1, processes), "worker")


def _plural(n: int, word: str) -> str:
    many = word[:-1] + "ies" if word.endswith("y") else word + "s"
    return f"{n:,} {word if n == 1 else many}"


def _sampling(
    cities: Sequence[CityPlan], recipe: Recipe, scheduler: Scheduler | None, *, in_workers: bool
) -> tuple[int, int, int, str]:
    """Files, bytes and memory (beyond the base) of sampling ``cities``, and its detail.
    ``in_workers``: each worker decodes its city (``sample``) instead of mapping the build's
    pixel cache."""
    s, out = recipe.sampling, recipe.output
    patch = image_bytes(s.patch_size**2, out.image_format, out.jpeg_quality)
    uav_each = 0 if recipe.uav is None else min(s.per_block, recipe.uav.per_block or s.per_block)
    blocks = sum(c.blocks for c in cities)
    samples, views = blocks * s.per_block, blocks * uav_each
    files = 2 * samples + views
    nbytes = samples * (patch + SAMPLE_JSON_BYTES + METADATA_ROW_BYTES) + views * (
        patch + UAV_JSON_BYTES
    )
    lanes, processes, who = _lanes(scheduler)
    block_bytes = s.per_block * (patch + SAMPLE_JSON_BYTES) + uav_each * (patch + UAV_JSON_BYTES)
    memory = lanes * int(IN_FLIGHT_FACTOR * block_bytes) + samples * COLLECTED_SAMPLE_BYTES
    memory += processes * WORKER_MEMORY
    if in_workers:
        largest = max((c.pixels for c in cities), default=0)
        memory += max(1, processes) * int(largest * CITY_BYTES_PER_PX) * (lanes > 0)
    detail = (
        f"{_plural(blocks, 'block')} x {s.per_block:,} poses = {_plural(samples, 'sample')}"
        + (f", {_plural(views, 'UAV view')}" if views else "")
        + f"; {who}"
    )
    return files, nbytes, memory, detail


def estimate_build(recipe: Recipe, scheduler: Scheduler | None = None) -> Estimate:
    """``build``: every city's image, DSM, tiles and samples, the tables and the manifest."""
    cities, unknown = recipe_cities(recipe)
    out = recipe.output
    files, nbytes, memory, detail = _sampling(cities, recipe, scheduler, in_workers=False)
    tiles = sum(c.tiles for c in cities)
    files += tiles + sum(3 + c.dsm for c in cities) + 4  # rsi.tif/.json, city.json, dsm.tif
    nbytes += sum(
        int(c.pixels * (CITY_IMAGE_BYTES_PER_PX + DSM_BYTES_PER_PX * c.dsm)) for c in cities
    )
    nbytes += tiles * (image_bytes(recipe.grid.tile_size**2, out.image_format, out.jpeg_quality)
                       + TILE_ROW_BYTES)  # fmt: skip
    nbytes += sum(c.blocks for c in cities) * BLOCK_ROW_BYTES + len(cities) * CITY_JSON_BYTES
    nbytes += files * MANIFEST_BYTES_PER_FILE
    # each worker ingests one city at a time (one worker: the main process; a remote Dask
    # cluster's: not counted); the pixel cache waits in the stage
    lanes, processes, _ = _lanes(scheduler)
    at_once = min(max(1, processes), len(cities)) if lanes else 0
    decode = at_once * max(
        (
            int(c.pixels * (SYNTH_BYTES_PER_PX if c.synthetic else CITY_BYTES_PER_PX))
            for c in cities
        ),
        default=0,
    )
    scratch = sum(c.pixels * (3 + 1 + 4 * c.dsm) for c in cities)
    sizes = ", ".join(f"{c.city_id} {c.width}x{c.height} px" for c in cities[:3])
    sizes += ", ..." if len(cities) > 3 else ""
    more = f"; size of {', '.join(unknown)} unknown until read" if unknown else ""
    return Estimate(
        "build", files, nbytes, BASE_MEMORY + decode + memory, scratch,
        f"{_plural(len(cities), 'city')}: {sizes}; {_plural(tiles, 'tile')}, {detail}{more}",
    )  # fmt: skip


def estimate_sample(
    recipe: Recipe,
    cities: Sequence[CityPlan],
    other_rows: int,
    manifest_bytes: int,
    scheduler: Scheduler | None = None,
) -> Estimate:
    """``sample``: the samples of ``cities`` (the recipe's sampling as overridden), with
    metadata.csv rewritten (``other_rows`` rows of other cities kept) and the manifest."""
    files, nbytes, memory, detail = _sampling(cities, recipe, scheduler, in_workers=True)
    nbytes += other_rows * METADATA_ROW_BYTES + manifest_bytes + files * MANIFEST_BYTES_PER_FILE
    return Estimate("sample", files + 2, nbytes, BASE_MEMORY + memory, 0, detail)


def estimate_render(
    rows: int,
    views: int,
    table_rows: int,
    patch_size: int,
    output: tuple[str, int],
    cities: Sequence[CityPlan],
    manifest_bytes: int,
    scheduler: Scheduler | None = None,
) -> Estimate:
    """``render``: ``views`` UAV views of the ``rows`` samples of ``cities`` (whose JSONs are
    rewritten), metadata.csv of ``table_rows`` rows and the manifest; ``output`` is the
    dataset's (image format, JPEG quality)."""
    view = image_bytes(patch_size**2, *output)
    files = views + rows + 2
    nbytes = views * (view + UAV_JSON_BYTES) + rows * SAMPLE_JSON_BYTES
    nbytes += table_rows * METADATA_ROW_BYTES + manifest_bytes + views * MANIFEST_BYTES_PER_FILE
    lanes, processes, who = _lanes(scheduler)
    largest = max((c.pixels for c in cities), default=0)
    per_block = rows / max(1, sum(c.blocks for c in cities))
    memory = BASE_MEMORY + table_rows * TABLE_ROW_MEMORY + processes * WORKER_MEMORY
    memory += (1 + processes) * int(largest * CITY_BYTES_PER_PX)  # each worker opens the city
    memory += lanes * int(IN_FLIGHT_FACTOR * per_block * (view + SAMPLE_JSON_BYTES))
    detail = f"{_plural(views, 'UAV view')} of {_plural(rows, 'sample')}"
    return Estimate("render", files, nbytes, memory, 0, f"{detail}; {who}")


def estimate_augment(
    images: Iterable[tuple[int, str]],
    json_rewrites: int,
    table_rows: int,
    manifest_bytes: int,
    workers: int,
) -> Estimate:
    """``augment``: one image per (source bytes, condition) in ``images``, ``json_rewrites``
    sample JSONs given a ``weather`` object, a table of ``table_rows`` and the manifest."""
    sizes = [(int(size * WEATHER_FACTOR.get(cond, 1.5)), size) for size, cond in images]
    n = len(sizes)
    out = sum(s for s, _ in sizes)
    files = n + json_rewrites + 2
    nbytes = out + json_rewrites * (SAMPLE_JSON_BYTES + WEATHER_JSON_BYTES)
    nbytes += table_rows * (METADATA_ROW_BYTES + WEATHER_ROW_BYTES) + manifest_bytes
    nbytes += n * MANIFEST_BYTES_PER_FILE
    mean = (out + sum(s for _, s in sizes)) / max(1, n)
    processes = workers if workers > 1 else 0
    memory = AUGMENT_BASE_MEMORY + table_rows * TABLE_ROW_MEMORY + processes * AUGMENT_WORKER_MEMORY
    memory += int((6 + workers) * 64 * mean)  # chunks of 64 images: queued, in workers
    detail = f"{_plural(n, 'augmented image')}, {_plural(json_rewrites, 'sample JSON')} rewritten"
    return Estimate(
        "augment", files, nbytes, memory, 0, f"{detail}; {_plural(max(1, workers), 'worker')}"
    )


def estimate_publish(
    parts: Sequence[tuple[int, int, int]],
    fmt: str,
    max_bytes: int,
    rows: int,
    scheduler: Scheduler | None = None,
    rows_per_group: int = 100,
) -> Estimate:
    """``publish``: its staged folder, from each config/split's (rows, distinct files, bytes
    of the files it packs or copies); ``rows``: the metadata rows read."""
    if fmt == "parquet":
        files = sum(max(1, math.ceil(b / max_bytes)) for _, _, b in parts if b > 0)
    else:
        files = sum(n + 1 for _, n, _ in parts)
    nbytes = sum(b for _, _, b in parts) + CARD_BYTES
    lanes, processes, who = _lanes(scheduler)
    per_row = max((b / max(1, r) for r, _, b in parts), default=0.0)
    memory = PUBLISH_BASE_MEMORY + rows * TABLE_ROW_MEMORY + processes * PUBLISH_WORKER_MEMORY
    memory += lanes * int(4 * rows_per_group * per_row)  # row groups read ahead, written
    shown = f"{fmt}, {_plural(len(parts), 'config/split')}; {who}"
    return Estimate("publish", files + 2, nbytes, memory, 0, shown)


def available_memory() -> int | None:
    """Bytes of memory available to a new process (``MemAvailable``), None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def preflight(
    estimate: Estimate, where: Path, check: SizeCheck | None = None, *, staged: int = 0
) -> bool:
    """Refuse ``estimate`` (a :class:`TooLargeError` naming the numbers) when it exceeds the
    free disk at ``where`` (less ``staged``: bytes an interrupted run already wrote), the
    available memory or :data:`MAX_FILES`, unless ``check.force``. Returns whether the step
    stops here (``check.dry_run``)."""
    check = check or SizeCheck()
    if not check.force:
        over: list[str] = []
        free = free_bytes(where)
        if free is not None and estimate.bytes + estimate.scratch - staged > free:
            over.append(f"the {format_bytes(free)} free on '{where}'")
        memory = available_memory()
        if memory is not None and estimate.memory > memory:
            over.append(f"the {format_bytes(memory)} of memory available")
        if estimate.files > MAX_FILES:
            over.append(f"the limit of {MAX_FILES:,} files")
        if over:
            raise TooLargeError(
                f"{estimate.line()}: more than {' and '.join(over)}",
                "check the recipe and options (per_block, --per-block, size, ...), free disk "
                "or memory, or pass --force-size to go ahead anyway",
            )
    return check.dry_run
