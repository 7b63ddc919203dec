"""The UAV settings of a dataset and what they give each sample: its seed, the values drawn
from it and its camera; the spec and the manifest's ``uav`` section as JSON records; and the
overrides a render applies to the recipe's spec.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import ParameterError
from bearing_data.geometry import patch_corners
from bearing_data.io.manifest import read_manifest
from bearing_data.recipes import UavSpec
from bearing_data.seeds import uav_seed
from bearing_data.uav.camera import UavCamera
from bearing_data.uav.render import ViewParams, draw_view_params, ground_height

__all__ = [
    "FRAMES",
    "SEED_DERIVATION",
    "SpecOverrides",
    "dataset_spec",
    "manifest_section",
    "sample_camera",
    "sample_params",
    "spec_record",
]

#: Largest tilt from nadir a render accepts, degrees.
MAX_TILT_DEG = 60.0

SEED_DERIVATION = (
    "per sample: numpy.random.SeedSequence(seed, spawn_key=(city_key, block_x, block_y, "
    "0x55415600 + uav.seed_offset, sample_index)); nine uniforms in order: tilt, exposure, "
    "white balance, gamma, haze density, shadow draw, sun azimuth, sun elevation, shadow strength"
)
FRAMES = (
    "local_grid_enu: metres, origin at the pose centre (u, v) at DSM height 0, x = grid east "
    "(image +x), y = grid north (image -y), z up; city pixel = (u + x/gsd, v - y/gsd). Camera "
    "(OpenCV): x image right, y image down, z optical axis; X_cam = R X_local + t; continuous "
    "UVP pixel = (fx X/Z + cx, fy Y/Z + cy), OpenCV index = continuous - 0.5"
)


def spec_record(spec: UavSpec) -> dict[str, Any]:
    """The spec as JSON (ranges as lists, nulls kept so a merge cannot leave stale values;
    ``source`` only when it is ``query``, so reference-epoch records read as before it existed)."""

    def lists(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {k: lists(v) for k, v in obj.items()}
        if isinstance(obj, tuple | list):
            return [lists(v) for v in obj]
        return obj

    out: dict[str, Any] = lists(asdict(spec))
    if spec.source == "reference":
        del out["source"]
    return out


def sample_params(record: dict[str, Any], spec: UavSpec, seed: int) -> ViewParams:
    """The values drawn for a sample (its JSON record) from its own seed."""
    seq = uav_seed(
        seed,
        str(record["city_id"]),
        int(record["block_x"]),
        int(record["block_y"]),
        int(record["sample_index"]),
        spec.seed_offset,
    )
    return draw_view_params(np.random.default_rng(seq), spec)


def sample_camera(
    record: dict[str, Any],
    spec: UavSpec,
    seed: int,
    dsm: NDArray[np.float32] | None,
    size: int | None = None,
) -> tuple[UavCamera, ViewParams]:
    """The camera a sample's UVP is rendered with: the drawn tilt, the spec's height, the
    ground height from the DSM under its patch."""
    p = sample_params(record, spec, seed)
    size = int(record["patch_size_px"]) if size is None else size
    u, v = (float(c) for c in record["center_px"])
    heading = float(record["heading_deg"])
    gsd = float(record["meters_per_pixel"])
    ground = ground_height(dsm, patch_corners(u, v, size, heading))
    height = spec.height_for(size * gsd)
    return UavCamera(u, v, gsd, size, heading, p.tilt_deg, height, ground), p


def manifest_section(spec: UavSpec, per_city: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The manifest's ``uav`` section."""
    return {
        "spec": spec_record(spec),
        "seed_derivation": SEED_DERIVATION,
        "frames": FRAMES,
        "camera": "pinhole above the pose, tilted forward along the heading; optical axis "
        "through the pose centre; focal length H/gsd so the nadir footprint is the patch",
        "layout": "uav/{city}/{block}/{sample_id}.{ext}; sample JSON key 'uav' "
        "(schemas/uav-camera.schema.json); metadata.csv column uav_path",
        "cities": per_city,
    }


def dataset_spec(root: Path) -> UavSpec:
    """The UAV spec of a dataset: its recipe's ``uav`` section, else the defaults."""
    data = read_manifest(root).get("recipe", {}).get("uav")
    return UavSpec() if not data else UavSpec.from_dict(data)


@dataclass(frozen=True)
class SpecOverrides:
    """Changes to a dataset's UAV spec for one render (the ``render`` command's options);
    ``None`` keeps the spec's value."""

    tilt_deg: tuple[float, float] | None = None
    height_m: float | None = None
    seed_offset: int | None = None
    #: False switches the photometric shift, the haze and the extra shadows off.
    photometric: bool = True
    #: The epoch the views are ray-cast over (``reference`` or ``query``).
    source: str | None = None

    def apply(self, spec: UavSpec) -> UavSpec:
        """``spec`` with these overrides, each checked first."""
        if self.tilt_deg is not None:
            lo, hi = self.tilt_deg
            if lo > hi:
                raise ParameterError(
                    f"--tilt '{lo:g},{hi:g}' has MIN above MAX", "write it as MIN,MAX"
                )
            if lo < 0 or hi > MAX_TILT_DEG:
                raise ParameterError(
                    f"--tilt {lo:g},{hi:g} must lie in [0, {MAX_TILT_DEG:g}] degrees"
                )
            spec = replace(spec, tilt_deg=(lo, hi))
        if self.height_m is not None:
            if self.height_m <= 0:
                raise ParameterError(f"--height {self.height_m} must be positive")
            spec = replace(spec, height_m=self.height_m)
        if self.seed_offset is not None:
            if self.seed_offset < 0:
                raise ParameterError(f"--seed-offset {self.seed_offset} must be 0 or more")
            spec = replace(spec, seed_offset=self.seed_offset)
        if self.source is not None:
            if self.source not in ("reference", "query"):
                raise ParameterError(
                    f"--source '{self.source}' is not an epoch", "use --source reference or query"
                )
            spec = replace(spec, source="query" if self.source == "query" else "reference")
        if not self.photometric:
            spec = replace(
                spec,
                photometric=replace(spec.photometric, enabled=False),
                haze=replace(spec.haze, enabled=False),
                shadow=replace(spec.shadow, enabled=False),
            )
        return spec
