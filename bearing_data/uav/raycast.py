"""Casting a UAV view's rays into a DSM: the first surface hit of every pixel's ray.

For every UVP pixel the ray from the camera is cast into the height field, all pixels at once:

1. **March** — the ray is sampled at a few heights z_k from just above the highest DSM value
   under the view down to the lowest (nearest-neighbour DSM look-ups with ``cv2.remap``); the
   first z_k at which the ray is at or below the surface brackets the first hit, so a tall
   object occludes what lies behind it. Steps are at most ``MARCH_DZ_M`` high and
   ``MARCH_STEP_PX`` long on the ground.
2. **Refine** — where both ends of a bracket lie over the same height the hit is on that
   plateau, exactly; elsewhere (walls, slopes) the bracket is bisected ``BISECTIONS`` times.
3. **Walls** — a hit on a building's side (the surface just beyond the hit is much higher than
   the hit) takes the colour of the roof edge: walls facing the camera show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.uav.camera import UavCamera

__all__ = [
    "BISECTIONS",
    "FLAT_M",
    "MARCH_DZ_M",
    "MARCH_STEP_PX",
    "MARCH_SUBSTEPS",
    "RENDERER_VERSION",
    "Rays",
    "camera_rays",
    "cast",
    "remap_flat",
    "wall_hits",
]

F32 = NDArray[np.float32]
Idx = NDArray[np.intp]

#: Version of the renderer's output, recorded with every rendered view (``renderer.version``):
#: bumped whenever the pixels a given pose, DSM and draw render to change. Records without it
#: were made by version 1 (the renderer of the first releases, whose pixels this one keeps).
RENDERER_VERSION = 1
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


@dataclass(frozen=True)
class Rays:
    """Ray coefficients: the ray at height z is at OpenCV index ``(x0 + kx z, y0 + ky z)`` of
    the city image, at distance ``(cz - z) * rk`` metres from the camera."""

    x0: F32
    kx: F32
    y0: F32
    ky: F32
    rk: F32
    cz: float

    def at(self, z: float | F32) -> tuple[F32, F32]:
        """Index maps of the rays at height z (a number or one height per ray)."""
        zz = np.float32(z) if isinstance(z, float) else z
        mx = self.kx * zz
        mx += self.x0
        my = self.ky * zz
        my += self.y0
        return mx, my

    def corner_bounds(self, z: float) -> tuple[float, float, float, float]:
        """Bounding box (index space) of the rays at height z (extreme at the corners)."""
        xs = [float(self.x0[i, j] + self.kx[i, j] * z) for i in (0, -1) for j in (0, -1)]
        ys = [float(self.y0[i, j] + self.ky[i, j] * z) for i in (0, -1) for j in (0, -1)]
        return min(xs), min(ys), max(xs), max(ys)


@cache
def _pixel_axis(size: int, focal_px: float) -> NDArray[np.float64]:
    """Normalised image-plane coordinate of each pixel centre along one axis: (c - size/2) / f."""
    return (np.arange(size, dtype=np.float64) + 0.5 - size / 2.0) / focal_px


def camera_rays(cam: UavCamera) -> Rays:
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
    return Rays(x0=x0, kx=kx, y0=y0, ky=ky, rk=rk, cz=float(c[2]))


def remap_flat(src: F32, mx: F32, my: F32, border: float) -> F32:
    """Nearest-neighbour ``cv2.remap`` of coordinate arrays of any shape (laid out 256 wide)."""
    shape = mx.shape
    fx, fy = mx.reshape(-1), my.reshape(-1)
    m = fx.size
    rows = -(-m // 256)
    pad = rows * 256 - m
    if pad:
        fx = np.concatenate([fx, np.full(pad, -1e6, np.float32)])
        fy = np.concatenate([fy, np.full(pad, -1e6, np.float32)])
    out = cv2.remap(src, fx.reshape(rows, 256), fy.reshape(rows, 256), cv2.INTER_NEAREST,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=border)  # fmt: skip
    return np.asarray(out, dtype=np.float32).reshape(-1)[:m].reshape(shape)


def _height_range(
    dsm: F32, rays: Rays, z_lo: float, z_hi: float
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


def _brackets(
    dsm: F32, guard: F32, origin: tuple[int, int], rays: Rays, top: float, dz: float, n: int,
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
        g = remap_flat(guard, mx, my, z_bot)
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
            h = remap_flat(dsm, smx, smy, z_bot)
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


def cast(
    dsm: F32 | None, cam: UavCamera, rays: Rays, dsm_max: float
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
    d_hi = remap_flat(dsm, *rays.at(hi), z_bot)
    d_lo = remap_flat(dsm, *rays.at(lo), z_bot)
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
            d_mid = remap_flat(dsm, x0 + kx * mid, y0 + ky * mid, z_bot)
            up = mid > d_mid
            e_hi, e_dhi = np.where(up, mid, e_hi), np.where(up, d_mid, e_dhi)
            e_lo, e_dlo = np.where(up, e_lo, mid), np.where(up, e_dlo, d_mid)
        plateau = e_dhi == e_dlo
        z_e = np.where(plateau, np.clip(e_dlo, e_lo, e_hi), (e_hi + e_lo) * np.float32(0.5))
        z_hit.reshape(-1)[edges] = z_e
    return z_hit, z_bot, z_top, edges


def wall_hits(
    dsm: F32, rays: Rays, z_hit: F32, z_bot: float, edges: Idx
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
    ahead = remap_flat(dsm, ex + ux, ey + uy, z_bot)
    on_wall = ahead - z_hit.reshape(-1)[edges] > np.float32(WALL_M)
    if not on_wall.any():
        return mx, my, None
    ids = edges[on_wall]
    mx.reshape(-1)[ids] += ux[on_wall]
    my.reshape(-1)[ids] += uy[on_wall]
    wall = np.zeros(z_hit.size, np.float32)
    wall[ids] = 1.0
    return mx, my, wall.reshape(z_hit.shape)
