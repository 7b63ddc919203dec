"""UAV views inside a dataset: a city's renderer, rendering a whole dataset (the ``render``
step), the ``uav`` section of the sample JSON and the ``uav_path`` column.

UVPs live at ``uav/{city}/{block}/{sample_id}.{jpg|png}``; the sample's JSON beside its
satellite-view patch gains a ``uav`` object (schemas/uav-camera.schema.json).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rasterio
from numpy.typing import NDArray
from rasterio.errors import RasterioError

from bearing_data import layout
from bearing_data.dataset import (
    dataset_city_size,
    dataset_recipe,
    load_dataset_city,
    read_city_record,
    read_sample_json,
    update_sample_json,
)
from bearing_data.errors import DatasetError, GeoreferenceError, ImageReadError, ParameterError
from bearing_data.estimate import CityPlan, Estimate, SizeCheck, estimate_render, preflight
from bearing_data.io.codecs import encode_image
from bearing_data.io.manifest import update_manifest
from bearing_data.io.staging import Stage, staged
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.parallel import LastOpened, Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.recipes import UavSpec
from bearing_data.sources.city import CityImage, write_geotiff
from bearing_data.uav.raycast import RENDERER_VERSION
from bearing_data.uav.render import render_view
from bearing_data.uav.spec import (
    SpecOverrides,
    dataset_spec,
    manifest_section,
    sample_camera,
    spec_record,
)
from bearing_data.uav.surface import Surface

__all__ = [
    "UAV_SCHEMA_VERSION",
    "UavRenderer",
    "UavReport",
    "render_dataset",
    "write_uav_paths",
]

UAV_SCHEMA_VERSION = "1.0"


@dataclass
class UavRenderer:
    """Renders the UVPs of one city: its pixels, DSM (or none), the spec and the root seed.

    ``spec.source`` picks the epoch: ``reference`` ray-casts over the city image and DSM,
    ``query`` over the city's query epoch and its own DSM (a synthetic epoch), else the city's.
    ``dsm_path`` is the dataset path of the city's DSM, recorded with each view.
    """

    city: CityImage
    spec: UavSpec
    size: int
    seed: int
    image_format: str = "jpg"
    jpeg_quality: int = 95
    dsm_path: str | None = None
    _surface: Surface | None = field(init=False, default=None, repr=False)
    _bgr: NDArray[np.uint8] = field(init=False, repr=False)
    _dsm: NDArray[np.float32] | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        self._bgr, self._dsm = self.city.bgr, self.city.dsm
        if self.spec.source == "query":
            q = self.city.query
            if q is None:
                raise DatasetError(
                    f"city '{self.city.city_id}' has no query epoch to render UAV views from",
                    "give it query: files or synthetic.query, or use uav source reference",
                )
            self._bgr = q.bgr
            if q.dsm is not None:
                self._dsm, self.dsm_path = q.dsm, layout.city_query_dsm(self.city.city_id)
        self._surface = Surface.of(self._dsm) if self._dsm is not None else None

    # ----------------------------------------------------------------- one sample
    def render(self, record: dict[str, Any]) -> tuple[NDArray[np.uint8], dict[str, Any]]:
        """A sample's UVP (BGR) and the ``uav`` object of its JSON."""
        cam, p = sample_camera(record, self.spec, self.seed, self._dsm, self.size)
        img = render_view(self._bgr, self._surface, cam, p, self.spec)
        sid, cid = str(record["sample_id"]), str(record["city_id"])
        block_id = f"{cid}_b{int(record['block_x']):02d}_{int(record['block_y']):02d}"
        rel = f"{layout.sample_dir('uav', cid, block_id)}/{sid}.{self.image_format}"
        has_dsm = self._dsm is not None
        uav: dict[str, Any] = {
            "schema_version": UAV_SCHEMA_VERSION,
            "image": f"{sid}.{self.image_format}",
            "image_path": rel,
            "source": "rendered",
            "size_px": self.size,
            "camera": cam.to_record(self.city.georef, float(record["true_heading_deg"])),
            "photometric": p.record(self.spec, has_dsm),
            "renderer": {
                "version": RENDERER_VERSION,
                "method": "dsm_ray_march" if has_dsm else "flat_ground",
                "dsm": self.dsm_path if has_dsm else None,
                "seed_offset": self.spec.seed_offset,
            },
            "capture": None,
        }
        if self.spec.source == "query":  # absent: the reference epoch (records as before)
            uav["epoch"] = "query"
        return img, uav

    def wanted(self, record: dict[str, Any]) -> bool:
        """Whether the spec renders this sample (``per_block``)."""
        n = self.spec.per_block
        return n is None or int(record["sample_index"]) < n

    def encode(self, img: NDArray[np.uint8]) -> bytes:
        return encode_image(img, self.image_format, self.jpeg_quality, bgr=True)


# --------------------------------------------------------------------------- tables, manifest
def write_uav_paths(stage: Stage, paths: dict[str, str], cities: set[str]) -> pd.DataFrame:
    """Stage metadata.csv with ``uav_path`` set from ``paths`` for the rows of ``cities``
    (empty for their other samples); other cities' rows keep their values."""
    meta = read_table(stage.current(layout.METADATA))
    if "uav_path" not in meta.columns:
        meta["uav_path"] = ""
    old = meta["uav_path"].fillna("").astype(str)
    ids = meta["sample_id"].astype(str)
    mine = meta["city_id"].astype(str).isin(cities)
    meta["uav_path"] = np.where(mine, ids.map(paths).fillna(""), old)
    stage.write_text(layout.METADATA, table_to_csv(meta))
    return meta


# --------------------------------------------------------------------------- DSM override
def _read_dsm(path: Path, city: CityImage, record: dict[str, Any]) -> NDArray[np.float32]:
    """A user DSM for a dataset city: the city's size, or the original image's size (then
    cropped by the city's recorded crop offset)."""
    try:
        with rasterio.open(path) as ds:
            dsm = ds.read(1).astype(np.float32)
            nodata = ds.nodata
    except RasterioError as exc:
        raise ImageReadError(path, str(exc).splitlines()[0]) from exc
    if nodata is not None:
        bad = dsm == np.float32(nodata)
        if bad.any():
            dsm[bad] = float(np.min(dsm[~bad])) if (~bad).any() else 0.0
    h, w = city.height, city.width
    if dsm.shape == (h, w):
        return np.ascontiguousarray(dsm)
    col, row = (int(c) for c in record.get("crop_offset", [0, 0]))
    if dsm.shape[0] >= row + h and dsm.shape[1] >= col + w and (col or row):
        return np.ascontiguousarray(dsm[row : row + h, col : col + w])
    raise GeoreferenceError(
        f"DSM '{path}' is {dsm.shape[1]}x{dsm.shape[0]} px but city '{city.city_id}' is {w}x{h} px",
        "give a DSM on the city image's pixel grid",
    )


def _parse_dsm_args(dsm: dict[str, Path] | None, ids: list[str]) -> dict[str, Path]:
    out = dict(dsm or {})
    for cid, path in out.items():
        if cid not in ids:
            raise ParameterError(f"--dsm names unknown city '{cid}'", f"cities: {', '.join(ids)}")
        if not Path(path).is_file():
            raise ImageReadError(path, "no such file", "check the --dsm path")
    return out


def _check_query_epochs(root: Path, cities: list[str]) -> None:
    """``source: query`` needs every rendered city to have a query epoch."""
    for cid in cities:
        if read_city_record(root, cid).get("query") is None:
            raise DatasetError(
                f"city '{cid}' has no query epoch to render UAV views from",
                "build it with query: files or synthetic.query, or render with --source reference",
            )


# --------------------------------------------------------------------------- the render step
@dataclass
class UavReport:
    """What ``render_dataset`` did."""

    root: Path
    views: dict[str, int]
    with_dsm: dict[str, bool]
    seconds: float
    render_seconds: float
    #: The pre-flight estimate (a dry run stops after it, with nothing written).
    estimate: Estimate | None = None

    @property
    def total(self) -> int:
        return sum(self.views.values())

    @property
    def views_per_second(self) -> float:
        return self.total / self.render_seconds if self.render_seconds > 0 else float("inf")


@dataclass(frozen=True)
class RenderJob:
    """What the render units of one city share (picklable: a worker reopens the city)."""

    root: Path
    city_id: str
    spec: UavSpec
    size: int
    seed: int
    image_format: str
    jpeg_quality: int
    #: A DSM given with --dsm, already cropped and staged (read from there, not the dataset).
    dsm_file: Path | None = None


@dataclass(frozen=True)
class RenderTask:
    """One work unit: the UVPs of one block's samples (their JSON paths)."""

    job: RenderJob
    json_paths: tuple[str, ...]


@dataclass
class RenderResult:
    files: list[tuple[str, bytes]]
    paths: dict[str, str]
    seconds: float


def _open_renderer(job: RenderJob) -> UavRenderer:
    """Open a job's city (and its --dsm override) and make its renderer."""
    city, _ = load_dataset_city(job.root, job.city_id)
    if job.dsm_file is not None:
        with rasterio.open(job.dsm_file) as ds:
            city = replace(city, dsm=ds.read(1).astype(np.float32))
    renderer = UavRenderer(
        city,
        job.spec,
        job.size,
        job.seed,
        job.image_format,
        job.jpeg_quality,
        layout.city_dsm(job.city_id) if city.dsm is not None else None,
    )
    return renderer


#: The renderer of the city a worker process has open.
_RENDERER: LastOpened[RenderJob, UavRenderer] = LastOpened(_open_renderer)


def run_render_task(task: RenderTask) -> RenderResult:
    """Render one block's UVPs: the images and the sample JSONs with their ``uav`` object."""
    renderer = _RENDERER.get(task.job)
    files: list[tuple[str, bytes]] = []
    paths: dict[str, str] = {}
    spent = 0.0
    for json_rel in task.json_paths:
        doc = read_sample_json(task.job.root, json_rel)
        doc.pop("uav", None)  # a re-rendered view goes last in the record, as in a build
        uav = None
        if renderer.wanted(doc):
            t1 = time.perf_counter()
            img, uav = renderer.render(doc)
            spent += time.perf_counter() - t1
            files.append((uav["image_path"], renderer.encode(img)))
            paths[str(doc["sample_id"])] = uav["image_path"]
        files.append((json_rel, update_sample_json(doc, "uav", uav)))
    return RenderResult(files, paths, spent)


def _render_estimate(
    root: Path, meta: pd.DataFrame, chosen: list[str], spec: UavSpec, scheduler: Scheduler | None
) -> Estimate:
    """The pre-flight estimate of rendering the samples of ``chosen`` cities."""
    recipe = dataset_recipe(root)
    rows = meta[meta["city_id"].astype(str).isin(chosen)]
    index = pd.to_numeric(rows["sample_index"], errors="coerce").fillna(0)
    views = len(rows) if spec.per_block is None else int((index < spec.per_block).sum())
    g = recipe.grid
    plans = [CityPlan(c, *dataset_city_size(root, c), g.tile_size, g.stride_tiles) for c in chosen]
    patch = int(pd.to_numeric(rows["patch_size"], errors="coerce").max())
    return estimate_render(
        len(rows), views, len(meta), patch,
        (recipe.output.image_format, recipe.output.jpeg_quality),
        plans, (root / layout.MANIFEST).stat().st_size, scheduler,
    )  # fmt: skip


def render_dataset(
    root: Path,
    *,
    cities: list[str] | None = None,
    dsm: dict[str, Path] | None = None,
    spec: UavSpec | None = None,
    overrides: SpecOverrides | None = None,
    view: str = "uav",
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
    size_check: SizeCheck | None = None,
) -> UavReport:
    """Render (or re-render) the UVPs of a built dataset's cities, staged.

    The spec defaults to the recipe's ``uav`` section (else the defaults) and is recorded in
    the manifest's recipe. ``dsm`` maps city ids to DSM GeoTIFFs (same grid) that replace or
    add the city's DSM; it is copied to ``cities/{city}/dsm.tif``. A city's previous UVPs,
    attached ones included, are replaced. Blocks are work units run by ``scheduler``
    (default: in this process); the output does not depend on it. ``overrides`` change the
    spec for this render (and are recorded with it); ``view`` must be ``uav``, the one view
    rendered. A render whose estimate exceeds the free disk or memory is refused before it
    writes anything (``size_check``; see :mod:`bearing_data.estimate`).
    """
    if view != "uav":
        raise ParameterError(f"--view '{view}' cannot be rendered", "use --view uav")
    progress = progress or NULL_PROGRESS
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "build one first: bearing-data build recipes/demo.yaml --out DATASET",
        )
    recipe = dataset_recipe(root)
    spec = spec or dataset_spec(root)
    if overrides is not None:
        spec = overrides.apply(spec)
    meta = read_table(root / layout.METADATA)
    if meta.empty:
        raise DatasetError(f"'{root}' has no samples", "run 'bearing-data sample' first")
    ids = sorted(meta["city_id"].astype(str).unique())
    chosen = cities or ids
    for cid in chosen:
        if cid not in ids:
            raise ParameterError(f"dataset has no samples of city '{cid}'", f"cities: {ids}")
    dsm_args = _parse_dsm_args(dsm, ids)
    if spec.source == "query":
        _check_query_epochs(root, chosen)
    estimate = _render_estimate(root, meta, chosen, spec, scheduler)
    if preflight(estimate, root, size_check):
        return UavReport(root, {}, {}, 0.0, 0.0, estimate)
    t0 = time.perf_counter()
    render_s: list[float] = []
    views: dict[str, int] = {}
    with_dsm: dict[str, bool] = {}
    paths: dict[str, str] = {}
    with staged(root) as stage, executor(scheduler) as ex:
        for cid in chosen:
            city, record = load_dataset_city(root, cid)
            dsm_file = None
            if cid in dsm_args:
                arr = _read_dsm(dsm_args[cid], city, record)
                write_geotiff(stage.file(layout.city_dsm(cid)), arr, city.georef)
                stage.add_existing(layout.city_dsm(cid))
                stage.write_json(layout.city_record(cid), {**record, "dsm": layout.city_dsm(cid)})
                dsm_file = stage.path / layout.city_dsm(cid)
            with_dsm[cid] = city.dsm is not None or dsm_file is not None
            del city
            rows = meta[meta["city_id"].astype(str) == cid]
            job = RenderJob(
                root,
                cid,
                spec,
                int(rows["patch_size"].iloc[0]),
                recipe.seed,
                recipe.output.image_format,
                recipe.output.jpeg_quality,
                dsm_file,
            )
            stage.replace_dir(f"uav/{cid}")
            progress.start(f"rendering {cid}", len(rows))
            by_block = rows.groupby(["block_x", "block_y"], sort=True)["json_path"]
            tasks = [RenderTask(job, tuple(g.astype(str))) for _, g in by_block]

            before = len(paths)

            def done(_i: int, r: RenderResult) -> None:
                stage.write_many(r.files)
                paths.update(r.paths)
                render_s.append(r.seconds)
                progress.advance(sum(1 for rel, _ in r.files if rel.endswith(".json")))

            ex.map(run_render_task, tasks, done, collect=False)
            _RENDERER.clear()
            views[cid] = len(paths) - before
        write_uav_paths(stage, paths, set(chosen))
        per_city = {
            cid: {"rendered": views[cid], "captured": 0, "dsm": with_dsm[cid]} for cid in chosen
        }
        uav_record = spec_record(spec)
        if recipe.uav is not None and recipe.uav.source == "query":
            uav_record["source"] = spec.source  # else the merge would keep the old 'query'
        update_manifest(
            stage,
            {
                "recipe": {"uav": uav_record},
                "uav": manifest_section(spec, per_city),
            },
        )
    return UavReport(root, views, with_dsm, time.perf_counter() - t0, sum(render_s))
