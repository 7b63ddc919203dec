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
    "SampleValues",
    "metadata_frame",
    "metadata_row",
    "sample_record",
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
class SampleValues:
    """One sample's pose and every value computed for it (plain Python numbers)."""

    sample_id: str
    index: int
    u: float
    v: float
    heading_deg: float
    draws: int
    lon: float
    lat: float
    gsd: float
    footprint_px: list[list[float]]
    footprint_lonlat: list[list[float]]
    true_heading_deg: float
    theta_deg: float
    convergence_deg: float
    labels: dict[str, float]
    ious: list[float]
    outside_fraction: float
    nodata_fraction: float
    m_per_deg_lon: float
    m_per_deg_lat: float
    #: Height of the orthographic camera whose footprint is the patch.
    camera_height_m: float
    #: Where a given pose came from (``sample --poses``); None for a drawn pose.
    pose: dict[str, Any] | None = None


def sample_record(f: BlockFrame, s: SampleValues) -> dict[str, Any]:
    """The sample's JSON record (schemas/sample.schema.json)."""
    patch_m = f.patch_size * s.gsd
    record: dict[str, Any] = {
        "schema_version": SAMPLE_SCHEMA_VERSION,
        "sample_id": s.sample_id,
        "image": f"{s.sample_id}.{f.image_format}",
        "image_path": f.image_path(s.sample_id),
        "city_id": f.city_id,
        "block_x": f.block.block_x,
        "block_y": f.block.block_y,
        "sample_index": s.index,
        "view": "satellite",
        "source": "satellite_crop",
        "center_px": [s.u, s.v],
        "center_lonlat": [s.lon, s.lat],
        "crs": f.crs,
        "meters_per_pixel": s.gsd,
        "patch_size_px": f.patch_size,
        "patch_size_m": patch_m,
        "footprint_px": s.footprint_px,
        "footprint_lonlat": s.footprint_lonlat,
        "heading_deg": s.heading_deg,
        "true_heading_deg": s.true_heading_deg,
        "theta_deg": s.theta_deg,
        "meridian_convergence_deg": s.convergence_deg,
        "camera": {
            "model": "orthographic_nadir",
            "height_above_ground_m": s.camera_height_m,
            "tilt_deg": 0.0,
            "fov_deg": math.degrees(2 * math.atan(patch_m / 2 / s.camera_height_m)),
        },
        "labels": {**s.labels, "norm_unit_px": f.norm_unit},
        "tiles": dict(zip(_SLOTS, f.tile_paths, strict=True)),
        "iou": dict(zip(_SLOTS, s.ious, strict=True)),
        "outside_fraction": s.outside_fraction,
        "nodata_fraction": s.nodata_fraction,
        "draws": s.draws,
        "meters_per_degree": {"lon": s.m_per_deg_lon, "lat": s.m_per_deg_lat},
    }
    if s.pose is not None:
        record["pose"] = s.pose
    query = f.query_path(s.sample_id)
    if query is not None:
        record["query_path"] = query
        if f.query_epoch is not None:
            record["query_epoch"] = f.query_epoch
    return record


def metadata_row(f: BlockFrame, s: SampleValues) -> dict[str, Any]:
    """The sample's row of ``metadata.csv`` (without ``uav_path``, which the UAV view adds)."""
    image = f.image_path(s.sample_id)
    row: dict[str, Any] = {
        "sample_id": s.sample_id,
        "city_id": f.city_id,
        "block_x": f.block.block_x,
        "block_y": f.block.block_y,
        "sample_index": s.index,
        "u": s.u,
        "v": s.v,
        "lon": s.lon,
        "lat": s.lat,
        "heading_deg": s.heading_deg,
        "true_heading_deg": s.true_heading_deg,
        "theta": s.theta_deg,
        **s.labels,
    }
    for k, rel in enumerate(f.tile_paths, start=1):
        row[f"p{k}_path"] = rel
    row["sat_path"] = image
    row["target_path"] = image
    row["json_path"] = f.json_path(s.sample_id)
    for k, iou in enumerate(s.ious, start=1):
        row[f"iou_p{k}"] = iou
    row["outside_fraction"] = s.outside_fraction
    row["nodata_fraction"] = s.nodata_fraction
    row["gsd_m"] = s.gsd
    row["patch_size"] = f.patch_size
    query = f.query_path(s.sample_id)
    if query is not None:
        row["query_path"] = query
    return row


def metadata_frame(
    rows: list[dict[str, Any]], *, has_uav: bool, has_query: bool = False
) -> pd.DataFrame:
    """metadata.csv rows as a table with the canonical columns (``uav_path`` after them when
    the recipe renders UAV views, then ``query_path`` when a city has a query image: empty
    for the samples of the other cities)."""
    columns = list(METADATA_COLUMNS) + ["uav_path"] * has_uav + ["query_path"] * has_query
    frame = pd.DataFrame(rows, columns=columns)
    if has_query:
        paths = frame["query_path"].astype(object)
        frame["query_path"] = paths.where(paths.notna(), "")
    return frame
