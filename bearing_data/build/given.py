"""Samples at given poses (``sample --poses``): each pose of a poses file placed in the block
whose sampling area contains its ground point, and the report of every pose that was not.

A pose goes to the first city (in id order) whose image holds its ground point, and there to
the block whose sampling area holds it, the nearest block centre where areas overlap. Its
heading label is the true heading turned into the city grid's (``heading_deg = true heading -
meridian convergence``, the convergence being ``Georeference.up_azimuth`` at the pose, the
same that gives every sample its ``true_heading_deg``). A pose outside every city, in a city's
margin outside every sampling area, or whose footprint touches more nodata than the recipe
allows is not sampled; the report (``poses/report.csv``, schemas/pose-report.schema.json)
lists every pose with its status and reason.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.build.rendering import footprint_fraction_invalid
from bearing_data.build.sampling import GivenPose, sample_id
from bearing_data.build.tiling import grid_for
from bearing_data.dataset import load_dataset_city, read_city_record
from bearing_data.errors import DatasetError
from bearing_data.geometry import BlockIndex, wrap_degrees
from bearing_data.recipes import Recipe
from bearing_data.sources.georef import Georeference
from bearing_data.uav.pose_table import PoseFile, ground_points
from bearing_data.uav.spec import dataset_spec

__all__ = ["POSES_SECTION", "REPORT_COLUMNS", "STATUSES", "PosePlan", "plan_poses"]

#: The manifest section of a dataset sampled at given poses.
POSES_SECTION = "poses"
#: A pose's status in the report: sampled, or why not.
STATUSES = ("sampled", "outside_city", "outside_blocks", "nodata")
#: Columns of poses/report.csv, in order.
REPORT_COLUMNS: tuple[str, ...] = (
    "row", "image", "pose_id", "lon", "lat", "heading", "tilt", "altitude",
    "ground_lon", "ground_lat", "status", "reason", "city_id", "block_x", "block_y",
    "sample_id", "u", "v", "nodata_fraction",
)  # fmt: skip


@dataclass
class PosePlan:
    """Where the poses of a file go: per city, per block, the poses in file order; and the
    report row of every pose."""

    file: PoseFile
    blocks: dict[str, dict[BlockIndex, tuple[GivenPose, ...]]]
    report: pd.DataFrame

    @property
    def counts(self) -> dict[str, int]:
        """Poses per status (every status listed)."""
        got = Counter(self.report["status"].astype(str))
        return {s: int(got.get(s, 0)) for s in STATUSES}

    def manifest_section(self, root: Path) -> dict[str, Any]:
        """The manifest's ``poses`` section: the file, its hash, and what became of its poses."""
        counts = self.counts
        return {
            "pose_source": self.file.source,
            "sha256": self.file.sha256,
            "file": layout.portable_path(self.file.path, root),
            "report": layout.POSE_REPORT,
            "rows": len(self.report),
            "sampled": counts.pop("sampled"),
            "not_sampled": counts,
            "cities": sorted(self.blocks),
        }


def _optional(table: pd.DataFrame, col: str) -> list[Any]:
    """A column's values as Python objects (floats for numbers), None where missing."""
    if col not in table.columns:
        return [None] * len(table)
    out: list[Any] = []
    for v in table[col].tolist():
        if isinstance(v, float | np.floating):
            out.append(float(v) if np.isfinite(v) else None)
        else:
            out.append(v)
    return out


def _pose_record(pf: PoseFile, i: int, row: dict[str, Any], offset_m: float) -> dict[str, Any]:
    return {
        "pose_source": pf.source,
        "sha256": pf.sha256,
        "row": i + 1,
        "image": row["image"],
        "pose_id": row["pose_id"],
        "lon": row["lon"],
        "lat": row["lat"],
        "true_heading_deg": row["heading"],
        "tilt_deg": row["tilt"],
        "altitude_m": row["altitude"],
        "ground_offset_m": offset_m,
    }


def plan_poses(root: Path, pf: PoseFile, recipe: Recipe, cities: list[str]) -> PosePlan:
    """Place every pose of ``pf`` in a block of one of ``cities`` (see the module docstring).

    Raises :class:`DatasetError` when no pose can be sampled (with the count of each reason)."""
    t = pf.table
    n = len(t)
    size = recipe.sampling.patch_size
    spec = dataset_spec(root)
    heading = wrap_degrees(t["heading"].to_numpy(dtype=float))
    rows: list[dict[str, Any]] = [
        {"row": i + 1, "image": img, "pose_id": pid, "lon": lo, "lat": la,
         "heading": float(h), "tilt": ti, "altitude": al}
        for i, (img, pid, lo, la, h, ti, al) in enumerate(zip(
            _optional(t, "image"), _optional(t, "sample_id"), _optional(t, "lon"),
            _optional(t, "lat"), heading.tolist(),
            _optional(t, "tilt"), _optional(t, "altitude"), strict=True,
        ))
    ]  # fmt: skip
    for r in rows:
        r.update(status="outside_city", reason="outside every city image of the dataset")
    placed: dict[str, dict[BlockIndex, list[GivenPose]]] = {}
    for cid in cities:
        record = read_city_record(root, cid)
        georef = Georeference.from_record(record["georeference"])
        grid = grid_for(georef.width, georef.height, recipe.grid)
        glon, glat, ahead = ground_points(t, spec.height_for(size * georef.gsd))
        u, v = georef.lonlat_to_pixel(glon, glat)
        todo = np.array([r["status"] == "outside_city" for r in rows])
        inside = todo & (u >= 0) & (u < georef.width) & (v >= 0) & (v < georef.height)
        if not inside.any():
            continue
        centres = np.array([grid.block_center(b) for b in grid.blocks()])
        blocks = grid.blocks()
        conv = georef.up_azimuth(u[inside], v[inside])
        grid_heading = np.full(n, np.nan)
        grid_heading[inside] = wrap_degrees(heading[inside] - conv)
        valid = None
        if float(record.get("nodata_fraction", 1.0)) > 0.0:
            valid = load_dataset_city(root, cid, with_dsm=False)[0].valid
        for i in np.flatnonzero(inside).tolist():
            r = rows[i]
            r.update(city_id=cid, u=float(u[i]), v=float(v[i]))
            r.update(ground_lon=float(glon[i]), ground_lat=float(glat[i]))
            dx, dy = u[i] - centres[:, 0], v[i] - centres[:, 1]
            ok = (dx >= -grid.half) & (dx < grid.half) & (dy >= -grid.half) & (dy < grid.half)
            if not ok.any():
                why = f"in city {cid} but outside every block's sampling area"
                r.update(status="outside_blocks", reason=why)
                continue
            cand = np.flatnonzero(ok)
            block = blocks[int(cand[np.argmin(np.hypot(dx[cand], dy[cand]))])]
            frac = 0.0
            if valid is not None:
                frac = footprint_fraction_invalid(valid, u[i], v[i], grid_heading[i], size)
            r.update(block_x=block.block_x, block_y=block.block_y, nodata_fraction=frac)
            limit = recipe.nodata.max_fraction
            if frac > limit:
                why = f"{frac:.1%} of the footprint on nodata (the recipe allows {limit:.1%})"
                r.update(status="nodata", reason=why)
                continue
            in_block = placed.setdefault(cid, {}).setdefault(block, [])
            r.update(status="sampled", reason="", sample_id=sample_id(cid, block, len(in_block)))
            record = _pose_record(pf, i, r, float(ahead[i]))
            in_block.append(GivenPose(float(u[i]), float(v[i]), float(grid_heading[i]), record))
    report = pd.DataFrame(rows).reindex(columns=list(REPORT_COLUMNS))
    for col in ("block_x", "block_y"):
        report[col] = report[col].astype("Int64")
    plan = PosePlan(
        pf, {c: {b: tuple(p) for b, p in bl.items()} for c, bl in placed.items()}, report
    )
    if not plan.blocks:
        counts = ", ".join(f"{k} {v}" for k, v in plan.counts.items() if v)
        raise DatasetError(
            f"none of the {n} poses in '{pf.path}' can be sampled ({counts})",
            "give poses over the dataset's cities: lon/lat in WGS84 degrees, inside a block's "
            "sampling area",
        )
    return plan
