"""Rendering a UAV view (UVP): inverse mapping with DSM parallax, then a photometric gap.

For every UVP pixel the ray from the camera is cast into the height field (the city's DSM, or
flat ground without one), all pixels at once:

1. **March** — the ray is sampled at a few heights z_k from just above the highest DSM value
   under the view down to the lowest (nearest-neighbour DSM look-ups with ``cv2.remap``); the
   first z_k at which the ray is at or below the surface brackets the first hit, so a tall
   object occludes what lies behind it. Steps are at most 2 m high and 4 px long on the ground.
2. **Refine** — two bisections of the bracket on the bilinear DSM, then a secant step.
3. **Shade** — the city image is sampled bilinearly (``cv2.remap``) at the hit points. A hit on
   a building's side (the surface just beyond the hit is much higher than the hit) takes the
   colour of the roof edge, darkened (``FACADE_SHADE``): walls facing the camera show.

Over flat ground the march is skipped and the mapping is the exact plane homography, so a nadir
camera reproduces the satellite-view patch. Then, in this order and as drawn per sample: extra
cast shadows from the DSM under a sun in another direction, haze growing with the camera-to-
surface distance, and exposure / white-balance / gamma through one lookup table.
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
from bearing_data.uav.raycast import FLAT_M, MARCH_DZ_M, camera_rays, cast, wall_hits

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


def _sample(src: F32, mx: F32, my: F32, interp: int, border: float, out: F32 | None = None) -> F32:
    res = cv2.remap(
        src, mx, my, interp, dst=out, borderMode=cv2.BORDER_CONSTANT, borderValue=border
    )
    return np.asarray(res, dtype=np.float32)


def _shadow_mask(dsm: F32, hx: F32, hy: F32, z_hit: F32, p: ViewParams, gsd: float,
                 z_bot: float, z_top: float) -> F32:  # fmt: skip
    """1 where the sun drawn for this view is blocked by the DSM: tested on every other pixel,
    then resized and softened (shadows have soft edges anyway)."""
    az, el = math.radians(p.sun_azimuth_deg), math.radians(p.sun_elevation_deg)
    run = 1.0 / math.tan(el)  # ground metres per metre of rise towards the sun
    sx, sy = np.float32(math.sin(az) * run / gsd), np.float32(-math.cos(az) * run / gsd)
    span = z_top - z_bot
    size = z_hit.shape[1], z_hit.shape[0]
    if span < FLAT_M:
        return np.zeros(z_hit.shape, np.float32)
    x, y, z = (np.ascontiguousarray(a[::2, ::2]) for a in (hx, hy, z_hit))
    z = z + np.float32(0.3)
    dz = max(span / SHADOW_STEPS, min(MARCH_DZ_M, SHADOW_STEP_PX * gsd / max(run, 1e-9)))
    blocked = np.zeros(z.shape, dtype=bool)
    mx, my = np.empty_like(x), np.empty_like(y)
    for j in range(1, math.ceil(span / dz) + 1):
        rise = np.float32(j * dz)
        np.multiply(sx, rise, out=mx)
        mx += x
        np.multiply(sy, rise, out=my)
        my += y
        h = _sample(dsm, mx, my, cv2.INTER_NEAREST, z_bot)
        h -= rise
        blocked |= h > z
    mask = cv2.resize(blocked.astype(np.float32), size, interpolation=cv2.INTER_LINEAR)
    return np.asarray(cv2.blur(mask, (3, 3)), dtype=np.float32)


def _lut(exposure: float, white_balance: float, gamma: float) -> U8:
    """A (1, 256, 3) BGR lookup table: per-channel gain, then the gamma curve."""
    i = np.arange(256, dtype=np.float64) / 255.0
    gains = (exposure * (1.0 - white_balance), exposure, exposure * (1.0 + white_balance))
    cols = [np.clip(i * gain, 0.0, 1.0) ** (1.0 / gamma) for gain in gains]
    return np.round(np.stack(cols, axis=-1) * 255.0).astype(np.uint8)[None]


def render_view(
    bgr: U8,
    dsm: F32 | None,
    cam: UavCamera,
    params: ViewParams,
    spec: UavSpec,
    *,
    dsm_max: float | None = None,
) -> U8:
    """The UVP (BGR, ``cam.size`` square) of a camera over a city image and its DSM.

    ``dsm`` is in metres on the city grid (None: flat ground at ``cam.ground_m``);
    ``dsm_max`` its maximum, when known (saves a pass over the DSM). Pixels whose rays leave
    the city image are black, as the satellite-view patch's are.
    """
    rays = camera_rays(cam)
    top = float(dsm.max()) if dsm is not None and dsm_max is None else (dsm_max or 0.0)
    z_hit, z_bot, z_top, edges = cast(dsm, cam, rays, top)
    if dsm is not None:
        mx, my, wall = wall_hits(dsm, rays, z_hit, z_bot, edges)
    else:
        mx, my = rays.at(z_hit)
        wall = None
    out = cv2.remap(bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    img = np.asarray(out, dtype=np.uint8)
    shade: F32 | None = None
    if wall is not None:
        shade = np.float32(1.0) - np.float32(1.0 - FACADE_SHADE) * wall
    if dsm is not None and params.shadow and spec.shadow.enabled:
        mask = _shadow_mask(dsm, mx, my, z_hit, params, cam.gsd, z_bot, z_top)
        if mask.any():
            dark = np.float32(1.0) - np.float32(params.shadow_strength) * mask
            shade = dark if shade is None else shade * dark
    if shade is not None:
        dark = np.float32(1.0) - shade  # sky-lit shade: red darkens most, blue least
        factor = cv2.merge([np.float32(1.0) - np.float32(t) * dark for t in (0.9, 0.95, 1.0)])
        img = np.asarray(cv2.multiply(img, factor, dtype=cv2.CV_8U), dtype=np.uint8)
    if params.haze_density_per_km > 0:
        dist_km = (np.float32(rays.cz) - z_hit) * rays.rk * np.float32(1e-3)
        trans = np.exp(-np.float32(params.haze_density_per_km) * dist_km).astype(np.float32)
        air = np.empty_like(img)
        air[...] = np.array(spec.haze.colour[::-1], np.uint8)  # RGB -> BGR
        img = np.asarray(cv2.blendLinear(img, air, trans, 1.0 - trans), dtype=np.uint8)
    if (params.exposure, params.white_balance, params.gamma) != (1.0, 0.0, 1.0):
        lut = _lut(params.exposure, params.white_balance, params.gamma)
        img = np.asarray(cv2.LUT(img, lut), dtype=np.uint8)
    return img
