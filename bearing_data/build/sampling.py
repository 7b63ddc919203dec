"""Pose sampling: the poses of a block and its satellite-view patches, JSON records and rows.

Each block is one work unit with its own seed, ``SeedSequence(seed, spawn_key=(city, bx, by))``,
so any subset of blocks, in any order or on any worker, reproduces the same samples.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearing_data import layout
from bearing_data.build.records import (
    LABEL_KEYS,
    BlockFrame,
    BlockValues,
    metadata_rows,
    sample_records,
)
from bearing_data.build.rendering import (
    block_source,
    block_warps,
    footprint_fraction_invalid,
    outside_fractions,
    warp_patch,
)
from bearing_data.geometry import (
    BlockIndex,
    GridSpec,
    Window,
    footprint_ious,
    heading_to_theta,
    heading_to_vector,
    normalize_offset,
    patch_corners,
    to_uccs,
    wrap_degrees,
)
from bearing_data.io.codecs import encode_image, json_bytes
from bearing_data.recipes import CameraSpec, OutputOptions, SamplingOptions
from bearing_data.seeds import block_seed
from bearing_data.sources.city import CityImage, NodataPolicy

__all__ = [
    "BlockResult",
    "GivenPose",
    "Pose",
    "SampleContext",
    "draw_poses",
    "render_block",
    "sample_id",
]

PoseFilter = Callable[[float, float, float], bool]


@dataclass(frozen=True)
class Pose:
    """A UAV pose: centre pixel (u, v), compass heading, and how many draws it took."""

    u: float
    v: float
    heading_deg: float
    draws: int = 1


@dataclass(frozen=True)
class GivenPose:
    """A pose given by the user (``sample --poses``, :mod:`bearing_data.build.given`): centre
    pixel, grid heading, and its sample JSON ``pose`` object (where it came from)."""

    u: float
    v: float
    heading_deg: float
    record: dict[str, Any] = field(compare=False, hash=False)


def sample_id(city_id: str, block: BlockIndex, index: int) -> str:
    """Stable sample id, e.g. ``34bc_b03_07_s042``."""
    return f"{block.name(city_id)}_s{index:03d}"


def draw_poses(
    window: Window,
    n: int,
    seq: np.random.SeedSequence,
    *,
    accept: PoseFilter | None = None,
    max_tries: int = 50,
) -> tuple[list[Pose], int]:
    """Draw ``n`` poses uniformly in ``window`` with uniform headings; return poses and drops.

    A pose rejected by ``accept`` is redrawn from the same stream up to ``max_tries`` times and
    dropped after that, so the result depends only on the seed and the filter.
    """
    rng = np.random.default_rng(seq)

    def pose(r: np.ndarray, draws: int) -> Pose:
        return Pose(
            window.col_off + float(r[0]) * window.width,
            window.row_off + float(r[1]) * window.height,
            float(r[2]) * 360.0,
            draws,
        )

    if accept is None:
        return [pose(r, 1) for r in rng.random((n, 3))], 0
    poses: list[Pose] = []
    dropped = 0
    for _ in range(n):
        for t in range(1, max_tries + 1):
            p = pose(rng.random(3), t)
            if accept(p.u, p.v, p.heading_deg):
                poses.append(p)
                break
        else:
            dropped += 1
    return poses, dropped


@dataclass(frozen=True)
class SampleContext:
    """Everything a block work unit needs, shared read-only by all blocks of a city."""

    city: CityImage
    grid: GridSpec
    sampling: SamplingOptions
    output: OutputOptions
    nodata: NodataPolicy
    camera: CameraSpec
    seed: int
    tile_paths: dict[str, str]


@dataclass
class BlockResult:
    """Encoded files (dataset-relative path -> bytes) and metadata rows of one block."""

    files: list[tuple[str, bytes]] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)
    redraws: int = 0
    dropped: int = 0


def render_block(
    ctx: SampleContext, block: BlockIndex, given: Sequence[GivenPose] | None = None
) -> BlockResult:
    """Draw a block's poses (or take the ``given`` ones, already checked for nodata) and
    produce each pose's patch, per-sample JSON and metadata row."""
    city, grid, size = ctx.city, ctx.grid, ctx.sampling.patch_size
    cid = city.city_id
    valid = city.valid
    max_frac = ctx.nodata.max_fraction

    accept: PoseFilter | None = None
    if valid is not None:

        def accept(u: float, v: float, h: float) -> bool:
            return footprint_fraction_invalid(valid, u, v, h, size) <= max_frac

    if given is None:
        poses, dropped = draw_poses(
            grid.sampling_window(block),
            ctx.sampling.per_block,
            block_seed(ctx.seed, cid, block),
            accept=accept,
            max_tries=ctx.nodata.max_tries,
        )
    else:
        poses, dropped = [Pose(g.u, g.v, g.heading_deg) for g in given], 0
    result = BlockResult(dropped=dropped, redraws=sum(p.draws - 1 for p in poses))
    if not poses:
        return result

    geo = city.georef
    us = np.array([p.u for p in poses])
    vs = np.array([p.v for p in poses])
    hs = np.array([p.heading_deg for p in poses])
    corners = patch_corners(us, vs, size, hs)
    lon, lat = geo.pixel_to_lonlat(us, vs)
    clon, clat = geo.pixel_to_lonlat(corners[..., 0], corners[..., 1])
    up_az = geo.up_azimuth(us, vs)
    m_lon, m_lat = geo.meters_per_degree(lon, lat)
    step = geo.distances(np.column_stack([us - 0.5, vs]), np.column_stack([us + 0.5, vs]))
    cx, cy = grid.block_center(block)
    slots = grid.block_tiles(block)
    full = Window(0, 0, city.width, city.height)
    source, affines, box = block_warps(city.bgr, corners, us, vs, hs, size)
    query = None if city.query is None else city.query.bgr
    if query is not None and box is not None:  # the second epoch, cut the same way
        query = block_source(query[box.slices()])
    border = ctx.sampling.border
    iou_table = footprint_ious(corners, [grid.tile_window(t) for t in slots], float(size * size))
    block_id = block.name(cid)
    frame = BlockFrame(
        city_id=cid,
        block=block,
        rel_dir=layout.sample_dir("sat", cid, block_id),
        image_format=ctx.output.image_format,
        crs=geo.crs.to_string(),
        patch_size=size,
        norm_unit=grid.norm_unit,
        tile_paths=tuple(ctx.tile_paths[t.name(cid)] for t in slots),
        query_dir=None if query is None else layout.sample_dir(layout.QUERY_DIR, cid, block_id),
        query_epoch=None if city.query is None else city.query.record.get("params"),
    )
    # per-pose values as Python floats, computed and converted once per block
    x_norms, y_norms = normalize_offset(us, vs, cx, cy, grid.norm_unit)
    x_uccss, y_uccss = to_uccs(x_norms, y_norms)
    cosas, sinas = heading_to_vector(hs)
    labels_all = [
        dict(zip(LABEL_KEYS, values, strict=True))
        for values in zip(
            *(a.tolist() for a in (x_norms, y_norms, x_uccss, y_uccss, cosas, sinas)), strict=True
        )
    ]
    thetas = heading_to_theta(hs).tolist()
    true_headings = wrap_degrees(hs + up_az).tolist()
    outsides = outside_fractions(corners, full, size * size)
    iou_rows = iou_table.tolist()
    corners_px = corners.tolist()
    corners_lonlat = np.stack([clon, clat], axis=-1).tolist()
    lons, lats, convergence, gsds = lon.tolist(), lat.tolist(), up_az.tolist(), step.tolist()
    m_lons, m_lats = m_lon.tolist(), m_lat.tolist()

    fmt, quality = frame.image_format, ctx.output.jpeg_quality
    sids = [sample_id(cid, block, i) for i in range(len(poses))]
    images: list[tuple[str, bytes]] = []
    for i, sid in enumerate(sids):
        patch = warp_patch(source, affines[i], size, border=border)
        images.append((frame.image_path(sid), encode_image(patch, fmt, quality, bgr=True)))
        if query is not None:  # the same pose cut from the second epoch, the same way
            qpatch = warp_patch(query, affines[i], size, border=border)
            qimage = encode_image(qpatch, fmt, quality, bgr=True)
            images.append((str(frame.query_path(sid)), qimage))
    values = BlockValues(
        sample_ids=sids,
        u=[p.u for p in poses],
        v=[p.v for p in poses],
        heading_deg=[p.heading_deg for p in poses],
        draws=[p.draws for p in poses],
        lon=lons,
        lat=lats,
        gsd=gsds,
        footprint_px=corners_px,
        footprint_lonlat=corners_lonlat,
        true_heading_deg=true_headings,
        theta_deg=thetas,
        convergence_deg=convergence,
        labels=labels_all,
        ious=iou_rows,
        outside_fraction=outsides,
        nodata_fraction=[
            footprint_fraction_invalid(valid, p.u, p.v, p.heading_deg, size) for p in poses
        ]
        if valid is not None
        else [0.0] * len(poses),
        m_per_deg_lon=m_lons,
        m_per_deg_lat=m_lats,
        camera_height_m=[ctx.camera.height_for(size * gsd) for gsd in gsds],
        pose=None if given is None else [g.record for g in given],
    )
    per_sample = 1 if query is None else 2  # image files per sample, in order
    for i, (sid, record) in enumerate(zip(sids, sample_records(frame, values), strict=True)):
        result.files.extend(images[i * per_sample : (i + 1) * per_sample])
        result.files.append((frame.json_path(sid), json_bytes(record)))
    result.rows = metadata_rows(frame, values)
    return result
