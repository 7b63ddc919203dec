"""Rendering a UAV view (UVP): inverse mapping with DSM parallax, then a photometric gap.

Every UVP pixel's ray from the camera is cast into the height field (the city's DSM, or flat
ground without one): ``bearing_data.uav.raycast.cast`` gives each pixel the point of the city
image to take its colour from (a wall hit takes the colour of the roof edge above it), the
hit's height and its distance from the camera. Then:

1. **Sample** — the city image is sampled bilinearly (``cv2.remap``, at 1/32 pixel) at those
   points.
2. **Finish** — one compiled pass (``kernels.finish_kernel``) over the sampled view: walls darkened
   (``FACADE_SHADE``), extra cast shadows from the DSM under a sun in another direction
   (``kernels.shadow_kernel`` on every other pixel, each sun ray stopped once above every
   column its tile's rays can reach; resized and softened), haze growing with the
   camera-to-surface distance, one rounding, and exposure / white-balance / gamma through one
   lookup table, as drawn per sample.

Over flat ground the mapping is the exact plane homography, so a nadir camera reproduces the
satellite-view patch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.recipes import UavSpec
from bearing_data.uav.camera import UavCamera
from bearing_data.uav.raycast import FLAT_M, Hits, cast
from bearing_data.uav.surface import Surface

__all__ = [
    "FACADE_SHADE",
    "ViewParams",
    "draw_view_params",
    "ground_height",
    "render_view",
]

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

#: Brightness factor of building walls seen by a tilted camera.
FACADE_SHADE = 0.65
#: Sun-ray steps of the extra-shadow test (at most) and their largest ground step (px).
SHADOW_STEPS = 12
SHADOW_STEP_PX = 6.0
#: Largest height step (m) of the sun-ray march.
SHADOW_DZ_M = 2.0
_IDENTITY = np.repeat(np.arange(256, dtype=np.uint8)[:, None], 3, axis=1)
_NO_MASK = np.zeros((0, 0), np.float32)


@dataclass(frozen=True)
class ViewParams:
    """Everything drawn for one UVP from its seed."""

    tilt_deg: float
    exposure: float
    white_balance: float
    gamma: float
    haze_density_per_km: float
    shadow: bool
    sun_azimuth_deg: float
    sun_elevation_deg: float
    shadow_strength: float

    def record(self, spec: UavSpec, has_dsm: bool) -> dict[str, Any]:
        """The ``uav.photometric`` object of the sample JSON."""
        ph, hz = spec.photometric, spec.haze
        return {
            "exposure": self.exposure if ph.enabled else 1.0,
            "white_balance": self.white_balance if ph.enabled else 0.0,
            "gamma": self.gamma if ph.enabled else 1.0,
            "haze_density_per_km": self.haze_density_per_km if hz.enabled else 0.0,
            "haze_colour": list(hz.colour),
            "shadow": (
                {
                    "sun_azimuth_deg": self.sun_azimuth_deg,
                    "sun_elevation_deg": self.sun_elevation_deg,
                    "strength": self.shadow_strength,
                }
                if self.shadow and has_dsm
                else None
            ),
            "facade_shade": FACADE_SHADE if has_dsm else None,
        }


def _lerp(r: float, lo_hi: tuple[float, float]) -> float:
    lo, hi = lo_hi
    return float(lo + r * (hi - lo))


def draw_view_params(rng: np.random.Generator, spec: UavSpec) -> ViewParams:
    """Tilt and photometric values of one UVP: nine uniforms, always drawn in this order, so
    switching an effect on or off never changes the others' values."""
    r = rng.random(9)
    ph, hz, sh = spec.photometric, spec.haze, spec.shadow
    return ViewParams(
        tilt_deg=_lerp(r[0], spec.tilt_deg),
        exposure=_lerp(r[1], ph.exposure) if ph.enabled else 1.0,
        white_balance=_lerp(r[2], ph.white_balance) if ph.enabled else 0.0,
        gamma=_lerp(r[3], ph.gamma) if ph.enabled else 1.0,
        haze_density_per_km=_lerp(r[4], hz.density_per_km) if hz.enabled else 0.0,
        shadow=bool(sh.enabled and r[5] < sh.probability),
        sun_azimuth_deg=float(r[6] * 360.0),
        sun_elevation_deg=_lerp(r[7], sh.sun_elevation_deg),
        shadow_strength=_lerp(r[8], sh.strength),
    )


def ground_height(dsm: F32 | None, corners: NDArray[np.float64]) -> float:
    """Ground height under a footprint: the 5th percentile of the DSM in its bounding box
    (every 4th pixel); 0 without a DSM. Roofs do not lift the camera; terrain does."""
    if dsm is None:
        return 0.0
    h, w = dsm.shape
    x0, y0 = np.floor(corners.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    return float(np.percentile(dsm[y0:y1:4, x0:x1:4], 5))


def _shadow_mask(surface: Surface, hits: Hits, p: ViewParams, gsd: float) -> F32 | None:
    """1 where the sun drawn for this view is blocked by the DSM (None: nowhere): tested on
    every other pixel, then resized and softened (shadows have soft edges anyway)."""
    from bearing_data.uav import kernels

    az, el = math.radians(p.sun_azimuth_deg), math.radians(p.sun_elevation_deg)
    run = 1.0 / math.tan(el)  # ground metres per metre of rise towards the sun
    span = hits.z_top - hits.z_bot
    if span < FLAT_M:
        return None
    dz = max(span / SHADOW_STEPS, min(SHADOW_DZ_M, SHADOW_STEP_PX * gsd / max(run, 1e-9)))
    steps = math.ceil(span / dz)
    sx, sy = math.sin(az) * run / gsd, -math.cos(az) * run / gsd  # px per metre of rise
    # The march stops once above every column it can still reach: those of the hits' box
    # stretched towards the sun by the longest march.
    x0, y0, x1, y1 = hits.box
    reach = steps * dz
    x0, x1 = (
        max(math.floor(x0 + min(sx * reach, 0.0)) - 1, 0),
        x1 + math.ceil(max(sx * reach, 0.0)) + 1,
    )
    y0, y1 = (
        max(math.floor(y0 + min(sy * reach, 0.0)) - 1, 0),
        y1 + math.ceil(max(sy * reach, 0.0)) + 1,
    )
    z_max = surface.height_range(x0, y0, min(x1, surface.cols), min(y1, surface.rows))[1]
    n = hits.z.shape[0]
    half = np.empty(((n + 1) // 2, (hits.z.shape[1] + 1) // 2), np.float32)
    kernels.shadow_kernel(surface.heights, surface.rows, surface.cols, surface.bmax, hits.mx,
                          hits.my, hits.z, sx, sy, dz, steps, hits.z_bot, z_max, half)  # fmt: skip
    if not half.any():
        return None
    mask = cv2.resize(half, (hits.z.shape[1], n), interpolation=cv2.INTER_LINEAR)
    return np.asarray(cv2.blur(mask, (3, 3)), dtype=np.float32)


def _lut(exposure: float, white_balance: float, gamma: float) -> U8:
    """A (256, 3) BGR lookup table: per-channel gain, then the gamma curve."""
    i = np.arange(256, dtype=np.float64) / 255.0
    gains = (exposure * (1.0 - white_balance), exposure, exposure * (1.0 + white_balance))
    cols = [np.clip(i * gain, 0.0, 1.0) ** (1.0 / gamma) for gain in gains]
    return np.ascontiguousarray(np.round(np.stack(cols, axis=-1) * 255.0).astype(np.uint8))


def render_view(
    bgr: U8,
    surface: Surface | F32 | None,
    cam: UavCamera,
    params: ViewParams,
    spec: UavSpec,
) -> U8:
    """The UVP (BGR, ``cam.size`` square) of a camera over a city image and its DSM.

    ``surface`` is the city's DSM (metres on the city grid) as a :class:`Surface`, made once
    per city (a bare array is prepared on every call); None: flat ground at ``cam.ground_m``.
    Pixels whose rays leave the city image are black, as the satellite-view patch's are.
    """
    from bearing_data.uav import kernels  # numba, loaded by the first render only

    if surface is not None and not isinstance(surface, Surface):
        surface = Surface.of(surface)
    hits = cast(surface, cam)
    mask = None
    if surface is not None and params.shadow and spec.shadow.enabled:
        mask = _shadow_mask(surface, hits, params, cam.gsd)
    if (params.exposure, params.white_balance, params.gamma) != (1.0, 0.0, 1.0):
        lut = _lut(params.exposure, params.white_balance, params.gamma)
    else:
        lut = _IDENTITY
    xy, frac = cv2.convertMaps(hits.mx, hits.my, cv2.CV_16SC2)  # sampled at 1/32 px
    out = cv2.remap(bgr, xy, frac, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0)  # fmt: skip
    img = np.ascontiguousarray(out, dtype=np.uint8)
    kernels.finish_kernel(
        img, hits.wall, FACADE_SHADE, _NO_MASK if mask is None else mask,
        float(params.shadow_strength), hits.dist_m, float(params.haze_density_per_km),
        np.array(spec.haze.colour[::-1], np.float64), lut,
    )  # fmt: skip
    return img
