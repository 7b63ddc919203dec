"""The pinhole camera of a UAV view (UVP): pose, intrinsics, extrinsics, rays and footprint.

Frames (recorded in every sample JSON's ``uav.camera`` and in ``schemas/uav-camera.schema.json``):

* **City pixels** — continuous coordinates of the city image, as everywhere in bearing-data:
  x right, y down, pixel corners on integers (OpenCV index = continuous - 0.5).
* **Local frame** (``local_grid_enu``) — metres, origin at the pose centre (u, v) at height 0
  of the DSM; x along image +x (grid east), y along image -y (grid north), z up. A local point
  (x, y) is city pixel ``(u + x / gsd, v - y / gsd)``, gsd being the sample's metres per
  pixel (the pixel grid is taken as square on the ground, which is exact for projected CRSs).
* **Camera frame** (OpenCV) — x image right, y image down, z along the optical axis.
  ``X_cam = R @ X_local + t``; a camera point projects to continuous UVP pixel
  ``(fx X/Z + cx, fy Y/Z + cy)``.

Pose: the camera is ``height_m`` above the ground height g under the pose (z = g + H). The tilt
from nadir leans the optical axis forward, along the heading; the camera sits H tan(tilt)
*behind* the pose centre so that the optical axis meets the ground (z = g) at (u, v): the UVP's
centre pixel sees the labelled point (CONVENTIONS section 3). The UVP's "up" points along the
heading, as the satellite-view patch's does. The focal length is H / gsd pixels, so the nadir
footprint is exactly the patch (``patch_size`` px of the city image); with tilt 0 over flat
ground the UVP *is* the satellite-view patch up to resampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bearing_data.sources.georef import Georeference

__all__ = ["FRAME", "UavCamera"]

FloatArray = NDArray[np.float64]

#: Name of the local frame the extrinsics are given in (see the module docstring).
FRAME = "local_grid_enu"


@dataclass(frozen=True)
class UavCamera:
    """A square pinhole camera looking at the pose centre (u, v) from above and behind.

    ``u, v`` are city pixels, ``gsd`` metres per pixel, ``size`` the UVP side in pixels,
    ``heading_deg`` the compass bearing of the UVP's up (clockwise from grid north),
    ``tilt_deg`` the tilt of the optical axis from nadir, ``height_m`` the height above the
    ground height ``ground_m`` (metres in the DSM's datum).
    """

    u: float
    v: float
    gsd: float
    size: int
    heading_deg: float
    tilt_deg: float
    height_m: float
    ground_m: float = 0.0

    def __post_init__(self) -> None:
        if not (self.gsd > 0 and self.height_m > 0 and self.size > 0):
            raise ValueError("gsd, height_m and size must be positive")
        if not 0.0 <= self.tilt_deg + self.fov_deg / 2 < 89.0:
            raise ValueError(
                f"tilt {self.tilt_deg} deg plus half the field of view "
                f"({self.fov_deg / 2:.1f} deg) must stay below the horizon"
            )

    # ----------------------------------------------------------------- intrinsics
    @property
    def focal_px(self) -> float:
        """Focal length in pixels: H / gsd, so the nadir footprint is the patch."""
        return self.height_m / self.gsd

    @property
    def fov_deg(self) -> float:
        """Full (horizontal = vertical) field of view in degrees."""
        return math.degrees(2.0 * math.atan(self.size / 2.0 / self.focal_px))

    @property
    def K(self) -> FloatArray:  # noqa: N802 - the usual name of the intrinsic matrix
        """Intrinsic matrix for continuous pixel coordinates (principal point = image centre)."""
        f, c = self.focal_px, self.size / 2.0
        return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])

    # ----------------------------------------------------------------- extrinsics
    @cached_property
    def R(self) -> FloatArray:  # noqa: N802 - the usual name of the rotation matrix
        """World (local frame) to camera rotation; its rows are the camera axes in the world."""
        h, t = math.radians(self.heading_deg), math.radians(self.tilt_deg)
        forward = np.array([math.sin(h), math.cos(h), 0.0])
        right = np.array([math.cos(h), -math.sin(h), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        z_c = math.sin(t) * forward - math.cos(t) * up  # optical axis
        y_c = -math.cos(t) * forward - math.sin(t) * up  # image down
        return np.stack([right, y_c, z_c])

    @cached_property
    def center(self) -> FloatArray:
        """Camera centre in the local frame (metres)."""
        h, t = math.radians(self.heading_deg), math.radians(self.tilt_deg)
        back = self.height_m * math.tan(t)
        return np.array([-back * math.sin(h), -back * math.cos(h), self.ground_m + self.height_m])

    @property
    def t(self) -> FloatArray:
        """Translation of the extrinsics: ``X_cam = R @ X_local + t``."""
        return np.asarray(-self.R @ self.center, dtype=np.float64)

    # ----------------------------------------------------------------- geometry
    def local_to_city(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """City pixels of local-frame ground coordinates (metres)."""
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        return self.u + xa / self.gsd, self.v - ya / self.gsd

    def city_to_local(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Local-frame metres of city pixels."""
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        return (xa - self.u) * self.gsd, (self.v - ya) * self.gsd

    def ray_directions(self, px: ArrayLike, py: ArrayLike) -> FloatArray:
        """World directions (..., 3) of the rays through continuous UVP pixels (px, py)."""
        f, c = self.focal_px, self.size / 2.0
        a = (np.asarray(px, float) - c) / f
        b = (np.asarray(py, float) - c) / f
        r = self.R
        return np.asarray(a[..., None] * r[0] + b[..., None] * r[1] + r[2], dtype=np.float64)

    def ground_hits(self, px: ArrayLike, py: ArrayLike, z: float | None = None) -> FloatArray:
        """Local points (..., 3) where the rays of UVP pixels meet the plane z (default: the
        ground height)."""
        plane = self.ground_m if z is None else z
        d = self.ray_directions(px, py)
        s = (plane - self.center[2]) / d[..., 2]
        return np.asarray(self.center + s[..., None] * d, dtype=np.float64)

    def project(self, points: ArrayLike) -> FloatArray:
        """Continuous UVP pixels (..., 2) of local points (..., 3) in front of the camera."""
        p = np.asarray(points, float)
        cam = p @ self.R.T + self.t
        uvw = cam @ self.K.T
        return np.asarray(uvw[..., :2] / uvw[..., 2:3], dtype=np.float64)

    def footprint_local(self) -> FloatArray:
        """Ground (z = ground height) corners (4, 3) of the UVP's corner rays: top-left,
        top-right, bottom-right, bottom-left (the satellite footprint's order)."""
        s = float(self.size)
        return self.ground_hits(np.array([0.0, s, s, 0.0]), np.array([0.0, 0.0, s, s]))

    def footprint_city(self) -> FloatArray:
        """The footprint corners (4, 2) in city pixels."""
        corners = self.footprint_local()
        x, y = self.local_to_city(corners[:, 0], corners[:, 1])
        return np.column_stack([x, y])

    def position_city(self) -> tuple[float, float]:
        """City pixel under the camera."""
        x, y = self.local_to_city(self.center[0], self.center[1])
        return float(x), float(y)

    # ----------------------------------------------------------------- record
    def to_record(self, georef: Georeference, true_heading_deg: float) -> dict[str, Any]:
        """The ``uav.camera`` object of the sample JSON (schemas/uav-camera.schema.json)."""
        foot = self.footprint_city()
        flon, flat = georef.pixel_to_lonlat(foot[:, 0], foot[:, 1])
        cx, cy = self.position_city()
        clon, clat = georef.pixel_to_lonlat(cx, cy)
        return {
            "model": "pinhole",
            "frame": FRAME,
            "height_above_ground_m": self.height_m,
            "ground_height_m": self.ground_m,
            "altitude_m": self.ground_m + self.height_m,
            "tilt_deg": self.tilt_deg,
            "heading_deg": self.heading_deg,
            "true_heading_deg": true_heading_deg,
            "roll_deg": 0.0,
            "fov_deg": self.fov_deg,
            "image_size_px": [self.size, self.size],
            "intrinsics": {
                "fx": self.focal_px,
                "fy": self.focal_px,
                "cx": self.size / 2.0,
                "cy": self.size / 2.0,
            },
            "extrinsics": {"R": self.R.tolist(), "t": self.t.tolist()},
            "meters_per_pixel": self.gsd,
            "position_local_m": self.center.tolist(),
            "position_px": [cx, cy],
            "position_lonlat": [float(clon), float(clat)],
            "footprint_px": foot.tolist(),
            "footprint_lonlat": np.column_stack([flon, flat]).tolist(),
        }
