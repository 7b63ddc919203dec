"""What a satellite-view sample says about itself: its per-sample JSON record and its row of
``metadata.csv``, built from the same values so the two always agree.

Key order is part of the output (the JSON is written as built), so both are spelled out here
field by field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pandas as pd

from bearing_data.geometry import BlockIndex
from bearing_data.io.tables import METADATA_COLUMNS

__all__ = [
    "LABEL_KEYS",
    "SAMPLE_SCHEMA_VERSION",
    "BlockFrame",
    "BlockValues",
    "metadata_columns",
    "metadata_frame",
    "metadata_rows",
    "sample_records",
]

SAMPLE_SCHEMA_VERSION = "1.0"
#: The label keys of a sample, in the order its JSON and metadata row list them.
LABEL_KEYS = ("x_norm", "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina")
_SLOTS = ("p1", "p2", "p3", "p4")


@dataclass(frozen=True)
class BlockFrame:
    """What every sample of one block shares: where its files go and what it refers to."""

    city_id: str
    block: BlockIndex
    #: Folder of the block's samples, e.g. ``sat/34bc/34bc_b03_07``.
    rel_dir: str
    image_format: str
    crs: str
    patch_size: int
    norm_unit: float
    #: Dataset paths of the block's four tiles, p1 to p4.
    tile_paths: tuple[str, ...]
    #: Folder of the block's query patches (``query/{city}/{block}``); None without a query.
    query_dir: str | None = None
    #: A synthetic query epoch's drawn values (city.json ``query.params``); None otherwise.
    query_epoch: dict[str, Any] | None = None

    def query_path(self, sample_id: str) -> str | None:
        """Where the sample's query patch goes (None when the city has no query image)."""
        if self.query_dir is None:
            return None
        return f"{self.query_dir}/{sample_id}.{self.image_format}"

    def image_path(self, sample_id: str) -> str:
        return f"{self.rel_dir}/{sample_id}.{self.image_format}"

    def json_path(self, sample_id: str) -> str:
        return f"{self.rel_dir}/{sample_id}.json"


@dataclass(frozen=True)
class BlockValues:
    """Every value computed for the samples of one block, one list per field (item ``i``
    belongs to sample ``i``; plain Python numbers), so a block's records are built in one
    pass without an object per sample."""

    sample_ids: list[str]
    u: list[float]
    v: list[float]
    heading_deg: list[float]
    draws: list[int]
    lon: list[float]
    lat: list[float]
    gsd: list[float]
    footprint_px: list[list[list[float]]]
    footprint_lonlat: list[list[list[float]]]
    true_heading_deg: list[float]
    theta_deg: list[float]
    convergence_deg: list[float]
    labels: list[dict[str, float]]
    ious: list[list[float]]
    outside_fraction: list[float]
    nodata_fraction: list[float]
    m_per_deg_lon: list[float]
    m_per_deg_lat: list[float]
    #: Height of the orthographic camera whose footprint is the patch.
    camera_height_m: list[float]
    #: Where each given pose came from (``sample --poses``); None for drawn poses.
    pose: list[dict[str, Any]] | None = None


def sample_records(f: BlockFrame, b: BlockValues) -> list[dict[str, Any]]:
    """The samples' JSON records (schemas/sample.schema.json), in sample order."""
    tiles = dict(zip(_SLOTS, f.tile_paths, strict=True))
    fmt, size, cid = f.image_format, f.patch_size, f.city_id
    bx, by, norm_unit = f.block.block_x, f.block.block_y, f.norm_unit
    poses = b.pose if b.pose is not None else [None] * len(b.sample_ids)
    out = []
    for (i, sid, u, v, lon, lat, gsd, corners, corners_ll, heading, true_heading, theta,
         convergence, labels, ious, outside, nodata, draws, m_lon, m_lat, height, pose) in zip(
        range(len(b.sample_ids)), b.sample_ids, b.u, b.v, b.lon, b.lat, b.gsd, b.footprint_px,
        b.footprint_lonlat, b.heading_deg, b.true_heading_deg, b.theta_deg, b.convergence_deg,
        b.labels, b.ious, b.outside_fraction, b.nodata_fraction, b.draws, b.m_per_deg_lon,
        b.m_per_deg_lat, b.camera_height_m, poses, strict=True,
    ):  # fmt: skip
        patch_m = size * gsd
        record: dict[str, Any] = {
            "schema_version": SAMPLE_SCHEMA_VERSION,
            "sample_id": sid,
            "image": f"{sid}.{fmt}",
            "image_path": f.image_path(sid),
            "city_id": cid,
            "block_x": bx,
            "block_y": by,
            "sample_index": i,
            "view": "satellite",
            "source": "satellite_crop",
            "center_px": [u, v],
            "center_lonlat": [lon, lat],
            "crs": f.crs,
            "meters_per_pixel": gsd,
            "patch_size_px": size,
            "patch_size_m": patch_m,
            "footprint_px": corners,
            "footprint_lonlat": corners_ll,
            "heading_deg": heading,
            "true_heading_deg": true_heading,
            "theta_deg": theta,
            "meridian_convergence_deg": convergence,
            "camera": {
                "model": "orthographic_nadir",
                "height_above_ground_m": height,
                "tilt_deg": 0.0,
                "fov_deg": math.degrees(2 * math.atan(patch_m / 2 / height)),
            },
            "labels": {**labels, "norm_unit_px": norm_unit},
            "tiles": tiles.copy(),
            "iou": dict(zip(_SLOTS, ious, strict=True)),
            "outside_fraction": outside,
            "nodata_fraction": nodata,
            "draws": draws,
            "meters_per_degree": {"lon": m_lon, "lat": m_lat},
        }
        if pose is not None:
            record["pose"] = pose
        query = f.query_path(sid)
        if query is not None:
            record["query_path"] = query
            if f.query_epoch is not None:
                record["query_epoch"] = f.query_epoch
        out.append(record)
    return out


def metadata_rows(f: BlockFrame, b: BlockValues) -> list[dict[str, Any]]:
    """The samples' rows of ``metadata.csv`` (without ``uav_path``, which the UAV view
    adds), in sample order."""
    cid, bx, by = f.city_id, f.block.block_x, f.block.block_y
    p1, p2, p3, p4 = f.tile_paths
    size = f.patch_size
    out = []
    for (i, sid, u, v, lon, lat, heading, true_heading, theta, labels, ious, outside, nodata,
         gsd) in zip(
        range(len(b.sample_ids)), b.sample_ids, b.u, b.v, b.lon, b.lat, b.heading_deg,
        b.true_heading_deg, b.theta_deg, b.labels, b.ious, b.outside_fraction,
        b.nodata_fraction, b.gsd, strict=True,
    ):  # fmt: skip
        image = f.image_path(sid)
        iou1, iou2, iou3, iou4 = ious
        row: dict[str, Any] = {
            "sample_id": sid,
            "city_id": cid,
            "block_x": bx,
            "block_y": by,
            "sample_index": i,
            "u": u,
            "v": v,
            "lon": lon,
            "lat": lat,
            "heading_deg": heading,
            "true_heading_deg": true_heading,
            "theta": theta,
            **labels,
            "p1_path": p1,
            "p2_path": p2,
            "p3_path": p3,
            "p4_path": p4,
            "sat_path": image,
            "target_path": image,
            "json_path": f.json_path(sid),
            "iou_p1": iou1,
            "iou_p2": iou2,
            "iou_p3": iou3,
            "iou_p4": iou4,
            "outside_fraction": outside,
            "nodata_fraction": nodata,
            "gsd_m": gsd,
            "patch_size": size,
        }
        query = f.query_path(sid)
        if query is not None:
            row["query_path"] = query
        out.append(row)
    return out


def metadata_columns(has_uav: bool, has_query: bool = False) -> list[str]:
    """The columns of a build's metadata.csv: the canonical ones, then ``uav_path`` when the
    recipe renders UAV views, then ``query_path`` when a city has a query image."""
    return list(METADATA_COLUMNS) + ["uav_path"] * has_uav + ["query_path"] * has_query


def metadata_frame(
    rows: list[dict[str, Any]], *, has_uav: bool, has_query: bool = False
) -> pd.DataFrame:
    """metadata.csv rows as a table with the canonical columns (``uav_path`` after them when
    the recipe renders UAV views, then ``query_path`` when a city has a query image: empty
    for the samples of the other cities)."""
    frame = pd.DataFrame(rows, columns=metadata_columns(has_uav, has_query))
    if has_query:
        paths = frame["query_path"].astype(object)
        frame["query_path"] = paths.where(paths.notna(), "")
    return frame
