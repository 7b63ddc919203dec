"""Casting a UAV view's rays into a DSM: the first surface hit of every pixel's ray.

The DSM is a field of square columns (nearest-neighbour look-ups with ``cv2.remap``); rays
leaving it land on the lowest height under the view. All rays are cast at once, in three passes:

1. **Grid** — the rays through the corners of a grid of ``GRID_PX`` x ``GRID_PX`` pixel cells
   are marched (step 3) from above the highest DSM value under the view to the lowest.
2. **Candidates** — each pixel's ray is tested at the heights its cell's four corner rays hit,
   highest first: a ray on a column top of exactly that height hits that plateau (a roof, the
   ground); a ray inside a column has its hit between that height and the one above (a wall);
   a ray above the surface goes on to the next height, and below the lowest to the floor.
   Only rays that pass a wall or a height none of their corners saw are marched; the cost is
   that a feature narrower than a cell that falls wholly between its corner rays can be missed.
3. **March** — a ray is sampled in segments at most ``MARCH_DZ_M`` high and ``MARCH_STEP_PX``
   long on the ground; a segment is searched (``MARCH_SUBSTEPS`` exact look-ups) when the DSM
   dilated by more than half a segment's length reaches its lower end at its middle, so no
   roof edge is stepped over, and the first sub-step at or below the surface brackets the hit.
   Where both ends of a bracket lie over the same height the hit is on that plateau, exactly;
   elsewhere (walls, slopes) the bracket is bisected ``BISECTIONS`` times.

All segments of all rays are looked up in one ``cv2.remap`` call, so the work is a few large
array operations, not a Python loop per step.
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
    "GRID_PX",
    "MARCH_DZ_M",
    "MARCH_STEP_PX",
    "MARCH_SUBSTEPS",
    "Rays",
    "camera_rays",
    "cast",
    "remap_flat",
    "wall_hits",
]

F32 = NDArray[np.float32]
Idx = NDArray[np.intp]

#: Largest height step (m) and ground step (city pixels) of the ray march.
MARCH_DZ_M = 8.0
MARCH_STEP_PX = 4.0
#: Exact-DSM steps inside a segment that may touch the surface.
MARCH_SUBSTEPS = 4
#: Bisections of a bracket that is not on a plateau.
BISECTIONS = 3
#: Side (UVP pixels) of the cells whose corner rays give the candidate heights.
GRID_PX = 4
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

    def flat(self) -> tuple[F32, F32, F32, F32]:
        """The four coefficient arrays, flattened (views)."""
        return self.x0.reshape(-1), self.kx.reshape(-1), self.y0.reshape(-1), self.ky.reshape(-1)


@cache
def _pixel_axis(size: int, focal_px: float) -> NDArray[np.float64]:
    """Normalised image-plane coordinate of each pixel centre along one axis: (c - size/2) / f."""
    return (np.arange(size, dtype=np.float64) + 0.5 - size / 2.0) / focal_px


def camera_rays(cam: UavCamera, positions: NDArray[np.float64] | None = None) -> Rays:
    """Rays through the pixel centres (or the given continuous UVP coordinates, the same along
    both axes); the direction is separable in (row, column)."""
    f32 = np.float32
    if positions is None:
        a = _pixel_axis(cam.size, cam.focal_px)
    else:
        a = (positions - cam.size / 2.0) / cam.focal_px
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


@dataclass(frozen=True)
class _Surface:
    """What the march of one view looks up: the DSM, its dilated crop (``guard``, origin
    ``gx, gy``), the floor height and the segment height."""

    dsm: F32
    guard: F32
    gx: float
    gy: float
    floor: float
    dz: float

    def height(self, x0: F32, kx: F32, y0: F32, ky: F32, z: F32) -> F32:
        """DSM height under rays at heights z (broadcast), the floor outside the DSM."""
        return remap_flat(self.dsm, kx * z + x0, ky * z + y0, self.floor)


def _march(s: _Surface, x0: F32, kx: F32, y0: F32, ky: F32, hi: F32, lo: F32) -> tuple[F32, F32]:
    """Per ray, a bracket (b_lo, b_hi) at most a sub-step high of its first hit below hi: the
    ray is above the surface at b_hi and at or below it at b_lo. The ray must be above the
    surface at hi and at or below it at lo (or lo the floor)."""
    f32 = np.float32
    n = np.maximum(np.ceil((hi - lo) / f32(s.dz)), f32(1.0))
    k = np.arange(int(n.max()), dtype=f32)[:, None]
    top = hi - k * f32(s.dz)
    low = np.maximum(top - f32(s.dz), lo)
    mid = (top + low) * f32(0.5)
    guard = remap_flat(s.guard, kx * mid + (x0 - f32(s.gx)), ky * mid + (y0 - f32(s.gy)), s.floor)
    cand = guard >= low
    cand &= k < n
    rays = np.arange(x0.size)
    last = (n - 1).astype(np.intp)
    cand[last, rays] = True
    # Every candidate segment of every ray searched at once (flat indices into (segment, ray)).
    pairs = np.flatnonzero(cand)
    ks, rs = np.divmod(pairs, x0.size)
    t, lw = top.reshape(-1)[pairs], low.reshape(-1)[pairs]
    step = (t - lw) * f32(1.0 / MARCH_SUBSTEPS)
    z = t - np.arange(1, MARCH_SUBSTEPS + 1, dtype=f32)[:, None] * step
    below = s.height(x0[rs], kx[rs], y0[rs], ky[rs], z) >= z
    below[-1] |= ks == last[rs]  # the last segment ends on the surface (or the floor)
    hit = np.zeros(cand.shape, dtype=bool)
    hit.reshape(-1)[pairs] = below.any(axis=0)
    first = np.zeros(cand.shape, dtype=np.int8)
    first.reshape(-1)[pairs] = below.argmax(axis=0)
    seg = hit.argmax(axis=0)  # the first segment with a sub-step at or below the surface
    t, lw = top[seg, rays], low[seg, rays]
    step = (t - lw) * f32(1.0 / MARCH_SUBSTEPS)
    b_hi = t - first[seg, rays].astype(f32) * step
    return b_hi - step, b_hi


def _refine(
    s: _Surface, x0: F32, kx: F32, y0: F32, ky: F32, lo: F32, hi: F32
) -> tuple[F32, NDArray[np.bool_]]:
    """Hit heights of bracketed rays, and which are not on a plateau (walls and slopes)."""
    f32 = np.float32
    d = s.height(x0, kx, y0, ky, np.stack([hi, lo]))
    d_hi, d_lo = d[0], d[1]
    z = np.minimum(np.maximum(d_lo, lo), hi)
    edge = d_hi != d_lo
    e = np.flatnonzero(edge)
    if e.size:
        ex0, ekx, ey0, eky = x0[e], kx[e], y0[e], ky[e]
        e_hi, e_lo, e_dhi, e_dlo = hi[e], lo[e], d_hi[e], d_lo[e]
        for _ in range(BISECTIONS):
            mid = (e_hi + e_lo) * f32(0.5)
            d_mid = s.height(ex0, ekx, ey0, eky, mid)
            up = mid > d_mid
            e_hi, e_dhi = np.where(up, mid, e_hi), np.where(up, d_mid, e_dhi)
            e_lo, e_dlo = np.where(up, e_lo, mid), np.where(up, e_dlo, d_mid)
        plateau = e_dhi == e_dlo
        z[e] = np.where(plateau, np.clip(e_dlo, e_lo, e_hi), (e_hi + e_lo) * f32(0.5))
    return z, edge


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


@cache
def _cells(size: int, cell: int) -> tuple[NDArray[np.float64], Idx]:
    """Grid positions (continuous UVP coordinates of the cell corners along one axis) and, per
    pixel (flat index), its cell (flat index into the cells)."""
    n = -(-size // cell)
    pos = np.minimum(np.arange(n + 1) * cell, size).astype(np.float64)
    c = np.arange(size) // cell
    return pos, (c[:, None] * n + c[None, :]).reshape(-1)


def _candidates(
    s: _Surface, rays: Rays, cam: UavCamera, top: float
) -> tuple[F32, Idx, F32, F32]:
    """Steps 1 and 2 of the module docstring: the plateau hit heights found (NaN elsewhere), and
    the rays left to march with their brackets (flat indices, lo, hi)."""
    f32 = np.float32
    n = cam.size
    pos, _ = _cells(n, GRID_PX)
    grid = camera_rays(cam, pos)
    gx0, gkx, gy0, gky = grid.flat()
    g_hi = np.full(gx0.size, f32(top))
    g_lo = np.full(gx0.size, f32(s.floor))
    b_lo, b_hi = _march(s, gx0, gkx, gy0, gky, g_hi, g_lo)
    zg = _refine(s, gx0, gkx, gy0, gky, b_lo, b_hi)[0].reshape(grid.x0.shape)
    c_hi = np.maximum(np.maximum(zg[:-1, :-1], zg[:-1, 1:]), np.maximum(zg[1:, :-1], zg[1:, 1:]))
    c_lo = np.minimum(np.minimum(zg[:-1, :-1], zg[:-1, 1:]), np.minimum(zg[1:, :-1], zg[1:, 1:]))
    cells = c_hi.shape[1] * GRID_PX, c_hi.shape[0] * GRID_PX
    z_hi = cv2.resize(c_hi, cells, interpolation=cv2.INTER_NEAREST)[:n, :n]
    z_lo = cv2.resize(c_lo, cells, interpolation=cv2.INTER_NEAREST)[:n, :n]
    d_hi = remap_flat(s.dsm, *rays.at(z_hi), s.floor).reshape(-1)
    zh, zl = z_hi.reshape(-1), z_lo.reshape(-1)
    z_hit = np.where(d_hi == zh, zh, f32(np.nan))
    inside = np.flatnonzero(d_hi > zh)  # a hit above the highest corner's
    above = np.flatnonzero(d_hi < zh)  # a hit below it: marched down to the lowest corner's
    x0, kx, y0, ky = (a[above] for a in rays.flat())
    zla = zl[above]
    d_lo = s.height(x0, kx, y0, ky, zla)
    under = d_lo < zla  # below even the lowest corner's: marched down to the floor
    idx = np.concatenate([inside, above])
    lo = np.concatenate([zh[inside], np.where(under, f32(s.floor), zla)])
    hi = np.concatenate([np.full(inside.size, f32(top)), zh[above]])
    return z_hit.reshape(-1), idx, lo, hi


def cast(
    dsm: F32 | None, cam: UavCamera, rays: Rays, dsm_max: float
) -> tuple[F32, float, float, Idx]:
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
    top = z_top + 0.01
    dz = min(MARCH_DZ_M, MARCH_STEP_PX / max(slope, 1e-9))
    r = math.ceil(MARCH_STEP_PX / 2) + 1
    guard = np.asarray(
        cv2.dilate(dsm[by0:by1, bx0:bx1], np.ones((2 * r + 1, 2 * r + 1), np.uint8)), np.float32
    )
    s = _Surface(dsm=dsm, guard=guard, gx=float(bx0), gy=float(by0), floor=z_bot, dz=dz)
    z_hit, idx, lo, hi = _candidates(s, rays, cam, top)
    edges = none
    if idx.size:
        x0, kx, y0, ky = (a[idx] for a in rays.flat())
        b_lo, b_hi = _march(s, x0, kx, y0, ky, hi, lo)
        z, edge = _refine(s, x0, kx, y0, ky, b_lo, b_hi)
        z_hit[idx] = z
        edges = np.sort(idx[edge])
    return z_hit.reshape(size, size), z_bot, z_top, edges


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
