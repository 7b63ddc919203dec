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
from functools import cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.recipes import UavSpec
from bearing_data.uav.camera import UavCamera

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
#: Largest height step (m) and ground step (city pixels) of the ray march.
MARCH_DZ_M = 2.0
MARCH_STEP_PX = 4.0
#: Exact-DSM steps inside the first segment that may touch the surface.
MARCH_SUBSTEPS = 4
#: Bisections of each ray's bracket (dz / MARCH_SUBSTEPS / 2**BISECTIONS high at the end).
BISECTIONS = 3
#: Height differences (m) below which the surface under a view counts as flat.
FLAT_M = 0.05
#: A hit is on a wall when the surface half a pixel further along the ray is this much higher.
WALL_M = 0.1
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


@cache
def _pixel_axis(size: int, focal_px: float) -> NDArray[np.float64]:
    """Normalised image-plane coordinate of each pixel centre along one axis: (c - size/2) / f."""
    return (np.arange(size, dtype=np.float64) + 0.5 - size / 2.0) / focal_px


@dataclass(frozen=True)
class _Rays:
    """Per-pixel ray coefficients: the ray at height z is at OpenCV index
    ``(x0 + kx z, y0 + ky z)`` of the city image, at distance ``(cz - z) * rk`` metres."""

    x0: F32
    kx: F32
    y0: F32
    ky: F32
    rk: F32
    cz: float

    def at(self, z: float | F32, out: tuple[F32, F32] | None = None) -> tuple[F32, F32]:
        """Index maps of the rays at height z (a number or one height per ray)."""
        zz = np.float32(z) if isinstance(z, float) else z
        mx, my = out if out is not None else (np.empty_like(self.x0), np.empty_like(self.y0))
        np.multiply(self.kx, zz, out=mx)
        mx += self.x0
        np.multiply(self.ky, zz, out=my)
        my += self.y0
        return mx, my

    def corner_bounds(self, z: float) -> tuple[float, float, float, float]:
        """Bounding box (index space) of the rays at height z (extreme at the corners)."""
        xs = [float(self.x0[i, j] + self.kx[i, j] * z) for i in (0, -1) for j in (0, -1)]
        ys = [float(self.y0[i, j] + self.ky[i, j] * z) for i in (0, -1) for j in (0, -1)]
        return min(xs), min(ys), max(xs), max(ys)


def _rays(cam: UavCamera) -> _Rays:
    """Ray coefficients of every pixel centre; the direction is separable in (row, column)."""
    f32 = np.float32
    a = _pixel_axis(cam.size, cam.focal_px)
    r = cam.R
    c = cam.center
    g = cam.gsd
    # direction = a * R[0] + b * R[1] + R[2]: a column term plus a row term per component.
    dx, dy, dz = (
        (a * r[0, k]).astype(f32)[None, :] + (a * r[1, k] + r[2, k]).astype(f32)[:, None]
        for k in range(3)
    )
    inv = f32(1.0) / dz
    kx = dx * inv
    kx *= f32(1.0 / g)
    ky = dy * inv
    ky *= f32(-1.0 / g)
    x0 = kx * f32(-c[2])
    x0 += f32(cam.u + c[0] / g - 0.5)
    y0 = ky * f32(-c[2])
    y0 += f32(cam.v - c[1] / g - 0.5)
    rk = dx * dx
    rk += dy * dy
    rk += dz * dz
    np.sqrt(rk, out=rk)
    rk *= -inv
    return _Rays(x0=x0, kx=kx, y0=y0, ky=ky, rk=rk, cz=float(c[2]))


def _sample(src: F32, mx: F32, my: F32, interp: int, border: float, out: F32 | None = None) -> F32:
    res = cv2.remap(
        src, mx, my, interp, dst=out, borderMode=cv2.BORDER_CONSTANT, borderValue=border
    )
    return np.asarray(res, dtype=np.float32)


def _height_range(
    dsm: F32, rays: _Rays, z_lo: float, z_hi: float
) -> tuple[float, float, tuple[int, int, int, int]]:
    """Lowest and highest DSM value in the box (x0, y0, x1, y1 in pixels, clipped to the
    DSM) the rays cross between heights z_lo and z_hi, and the box."""
    h, w = dsm.shape
    boxes = [rays.corner_bounds(z_lo), rays.corner_bounds(z_hi)]
    x0 = max(math.floor(min(b[0] for b in boxes)) - 1, 0)
    y0 = max(math.floor(min(b[1] for b in boxes)) - 1, 0)
    x1 = min(math.ceil(max(b[2] for b in boxes)) + 2, w)
    y1 = min(math.ceil(max(b[3] for b in boxes)) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return z_lo, z_lo, (0, 0, 0, 0)
    lo, hi = cv2.minMaxLoc(dsm[y0:y1, x0:x1])[:2]
    return float(lo), float(hi), (x0, y0, x1, y1)


def _remap_flat(src: F32, mx: F32, my: F32, interp: int, border: float) -> F32:
    """``cv2.remap`` of 1-D coordinate arrays (laid out 256 wide, padded)."""
    m = mx.size
    rows = -(-m // 256)
    pad = rows * 256 - m
    if pad:
        mx = np.concatenate([mx, np.full(pad, -1e6, np.float32)])
        my = np.concatenate([my, np.full(pad, -1e6, np.float32)])
    out = cv2.remap(src, mx.reshape(rows, 256), my.reshape(rows, 256), interp,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=border)  # fmt: skip
    return np.asarray(out, dtype=np.float32).reshape(-1)[:m]


def _brackets(
    dsm: F32, guard: F32, origin: tuple[int, int], rays: _Rays, top: float, dz: float, n: int,
    z_bot: float,
) -> F32:  # fmt: skip
    """Per ray, the height just above its first surface hit (to within dz / MARCH_SUBSTEPS).

    Segment k of a ray spans heights [top - k dz, top - (k-1) dz]. Going down segment by
    segment, a ray is a candidate when the guard (the DSM dilated by more than half a
    segment's ground length) at the segment's middle reaches the segment's lower end, so no
    thin roof edge is stepped over; candidates are searched in MARCH_SUBSTEPS steps on the
    exact DSM, and the first step at or below the surface ends the ray's march.
    """
    f32 = np.float32
    shape = rays.x0.shape
    x0, kx, y0, ky = (a.reshape(-1) for a in (rays.x0, rays.kx, rays.y0, rays.ky))
    gx0, gy0 = x0 - f32(origin[0]), y0 - f32(origin[1])
    total = x0.size
    hi = np.full(total, f32(z_bot), np.float32)
    still = np.ones(total, dtype=bool)
    cand = np.empty(total, dtype=bool)
    mx, my = np.empty(total, f32), np.empty(total, f32)
    sub = MARCH_SUBSTEPS
    for k in range(1, n + 1):
        z_seg = top - k * dz
        z_mid = f32(z_seg + dz / 2)
        np.multiply(kx, z_mid, out=mx)
        mx += gx0
        np.multiply(ky, z_mid, out=my)
        my += gy0
        g = _remap_flat(guard, mx, my, cv2.INTER_NEAREST, z_bot)
        if k < n:
            np.greater_equal(g, f32(z_seg), out=cand)
            cand &= still
        else:  # every ray ends in the last segment; those with only floor around, on it
            np.greater(g, f32(z_bot), out=cand)
            cand &= still
            still &= ~cand  # hi is already the floor height for them
        idx = np.flatnonzero(cand)
        if idx.size == 0:
            continue
        z_start = top - (k - 1) * dz
        dense = idx.size * 4 > total
        if dense:
            sx0, skx, sy0, sky = x0, kx, y0, ky
        else:
            sx0, skx, sy0, sky = x0[idx], kx[idx], y0[idx], ky[idx]
        m = sx0.size
        above = np.ones(m, dtype=bool)
        below = np.empty(m, dtype=bool)
        count = np.zeros(m, dtype=np.int32)
        smx, smy = (mx, my) if dense else (np.empty(m, f32), np.empty(m, f32))
        for j in range(1, sub + 1):
            z = f32(z_start - j * dz / sub)
            np.multiply(skx, z, out=smx)
            smx += sx0
            np.multiply(sky, z, out=smy)
            smy += sy0
            h = _remap_flat(dsm, smx, smy, cv2.INTER_NEAREST, z_bot)
            np.less(h, z, out=below)
            above &= below
            count += above
        if dense:
            count = count[idx]
        found = count < sub if k < n else np.ones(idx.size, dtype=bool)
        done = idx[found]
        hi[done] = f32(z_start) - f32(dz / sub) * count[found].astype(f32)
        still[done] = False
        if not still.any():
            break
    return hi.reshape(shape)


def _cast(
    dsm: F32 | None, cam: UavCamera, rays: _Rays, dsm_max: float
) -> tuple[F32, float, float, NDArray[np.intp]]:
    """Height of each ray's first surface hit, the lowest and highest DSM value under the view
    (rays leaving the DSM land on the lowest), and the rays whose hit is not on a plateau
    (flat indices: walls and slopes)."""
    size = cam.size
    none = np.zeros(0, dtype=np.intp)
    if dsm is None:
        return np.full((size, size), np.float32(cam.ground_m)), cam.ground_m, cam.ground_m, none
    z_bot, z_top, _ = _height_range(dsm, rays, cam.ground_m, max(dsm_max, cam.ground_m))
    z_bot, z_top, (bx0, by0, bx1, by1) = _height_range(dsm, rays, min(z_bot, cam.ground_m), z_top)
    if z_top - z_bot < FLAT_M:
        return np.full((size, size), np.float32(z_bot)), z_bot, z_top, none
    # Ground distance per metre of height at the most oblique ray (a corner).
    slope = max(
        math.hypot(float(rays.kx[i, j]), float(rays.ky[i, j])) for i in (0, -1) for j in (0, -1)
    )
    dz_max = min(MARCH_DZ_M, MARCH_STEP_PX / max(slope, 1e-9))
    top = z_top + 0.01
    n = max(1, math.ceil((top - z_bot) / dz_max))
    dz = (top - z_bot) / n
    r = math.ceil(MARCH_STEP_PX / 2) + 1
    guard = np.asarray(
        cv2.dilate(dsm[by0:by1, bx0:bx1], np.ones((2 * r + 1, 2 * r + 1), np.uint8)), np.float32
    )
    hi = _brackets(dsm, guard, (bx0, by0), rays, top, dz, n, z_bot)
    lo = hi - np.float32(dz / MARCH_SUBSTEPS)
    np.maximum(lo, np.float32(z_bot), out=lo)
    mx, my = rays.at(hi)
    d_hi = _sample(dsm, mx, my, cv2.INTER_NEAREST, z_bot)
    rays.at(lo, (mx, my))
    d_lo = _sample(dsm, mx, my, cv2.INTER_NEAREST, z_bot)
    # The DSM is a field of square columns (nearest neighbour). Where both ends of a bracket
    # lie over the same height (a roof, the ground) the hit is on that plateau, exactly;
    # elsewhere (walls, slopes) the bracket is bisected, on those rays only.
    z_hit = np.minimum(np.maximum(d_lo, lo), hi)
    edges = np.flatnonzero(d_hi.reshape(-1) != d_lo.reshape(-1))
    if edges.size:
        x0, kx, y0, ky = (a.reshape(-1)[edges] for a in (rays.x0, rays.kx, rays.y0, rays.ky))
        e_hi, e_lo = hi.reshape(-1)[edges], lo.reshape(-1)[edges]
        e_dhi, e_dlo = d_hi.reshape(-1)[edges], d_lo.reshape(-1)[edges]
        for _ in range(BISECTIONS):
            mid = (e_hi + e_lo) * np.float32(0.5)
            d_mid = _remap_flat(dsm, x0 + kx * mid, y0 + ky * mid, cv2.INTER_NEAREST, z_bot)
            up = mid > d_mid
            e_hi, e_dhi = np.where(up, mid, e_hi), np.where(up, d_mid, e_dhi)
            e_lo, e_dlo = np.where(up, e_lo, mid), np.where(up, e_dlo, d_mid)
        plateau = e_dhi == e_dlo
        z_e = np.where(plateau, np.clip(e_dlo, e_lo, e_hi), (e_hi + e_lo) * np.float32(0.5))
        z_hit.reshape(-1)[edges] = z_e
    return z_hit, z_bot, z_top, edges


def _walls(
    dsm: F32, rays: _Rays, z_hit: F32, z_bot: float, edges: NDArray[np.intp]
) -> tuple[F32, F32, F32 | None]:
    """Sampling coordinates of the colours, and the wall mask (1.0 on walls, or None).

    A hit (among the non-plateau ones) is on a wall when the column just beyond it (half a
    pixel further along the ray) rises above it; its colour is then taken from that column's
    top edge (the roof edge).
    """
    mx, my = rays.at(z_hit)
    if edges.size == 0:
        return mx, my, None
    kx, ky = rays.kx.reshape(-1)[edges], rays.ky.reshape(-1)[edges]
    ex, ey = mx.reshape(-1)[edges], my.reshape(-1)[edges]
    # Rays go down, so a point further from the camera lies against (kx, ky).
    scale = np.float32(-0.5) / (np.sqrt(kx * kx + ky * ky) + np.float32(1e-6))
    ux, uy = kx * scale, ky * scale  # half a pixel, away from the camera
    ahead = _remap_flat(dsm, ex + ux, ey + uy, cv2.INTER_NEAREST, z_bot)
    on_wall = ahead - z_hit.reshape(-1)[edges] > np.float32(WALL_M)
    if not on_wall.any():
        return mx, my, None
    ids = edges[on_wall]
    mx.reshape(-1)[ids] += ux[on_wall]
    my.reshape(-1)[ids] += uy[on_wall]
    wall = np.zeros(z_hit.size, np.float32)
    wall[ids] = 1.0
    return mx, my, wall.reshape(z_hit.shape)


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
    rays = _rays(cam)
    top = float(dsm.max()) if dsm is not None and dsm_max is None else (dsm_max or 0.0)
    z_hit, z_bot, z_top, edges = _cast(dsm, cam, rays, top)
    if dsm is not None:
        mx, my, wall = _walls(dsm, rays, z_hit, z_bot, edges)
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
