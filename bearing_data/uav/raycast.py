"""Casting a UAV view's rays into a DSM: the first surface hit of every pixel's ray.

The DSM is a field of square columns (pixel (r, c) is a column of height ``dsm[r, c]`` over
OpenCV index square [c - 0.5, c + 0.5) x [r - 0.5, r + 0.5); off the DSM the ground is the lowest
height under the view). Every pixel's ray is traced exactly through it, one compiled loop per
ray (``_cast_kernel``), from just above the highest DSM value under the view down to the lowest:

1. **Blocks** — the ray walks the grid of ``BLOCK`` x ``BLOCK`` cell blocks it crosses (a 2-D
   DDA); a block whose highest column stays below the ray all the way across is skipped.
2. **Cells** — in any other block the ray walks the cells it crosses, in order; the first
   column the ray is at or below when it leaves the cell is hit: on its roof (the ray was above
   it when it entered) at the roof's height, or on its side (it entered below the top) where it
   entered, so a tall object occludes what lies behind it. No step size, no bisection: the hit
   is exact up to rounding.
3. **Walls** — a hit on a column's side more than ``WALL_M`` below its top is a wall facing the
   camera; its colour is taken from the column's top edge (half a pixel further along the ray).

Pixels of even row and column are traced first; a pixel between traced ones that all hit roofs
(or ground) of one height, and whose own ray meets a column of that height at that height,
takes that hit without a trace (a pole narrower than two pixels' ray spacing can hide between
them); every other pixel is traced.

Over flat ground (no DSM, or one flatter than ``FLAT_M`` under the view) every ray meets the
plane; the mapping is then the exact plane homography.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.uav.camera import UavCamera
from bearing_data.uav.jit import inline, kernel

__all__ = ["BLOCK", "FLAT_M", "RENDERER_VERSION", "WALL_M", "Hits", "cast"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

#: Version of the renderer's output, recorded with every rendered view (``renderer.version``):
#: bumped whenever the pixels a given pose, DSM and draw render to change. Records without it
#: were made by version 1 (the stepped ray march of the first releases); version 2 traces every
#: ray exactly through the DSM's columns and samples, shades and hazes in one compiled pass.
RENDERER_VERSION = 2
#: Side (cells) of the blocks whose highest column lets a ray skip them.
BLOCK = 8
#: Height differences (m) below which the surface under a view counts as flat.
FLAT_M = 0.05
#: A hit on a column's side this much (m) below its top is on a wall.
WALL_M = 0.1


@dataclass(frozen=True)
class Hits:
    """Where every pixel's ray meets the surface.

    ``mx, my``: OpenCV index coordinates in the city image to take the pixel's colour from;
    ``z``: height of the hit (m); ``dist_m``: camera-to-hit distance (m); ``wall``: 1 where the
    hit is on a wall; ``z_bot, z_top``: lowest and highest DSM value under the view.
    """

    mx: F32
    my: F32
    z: F32
    dist_m: F32
    wall: NDArray[np.uint8]
    z_bot: float
    z_top: float


@cache
def _pixel_axis(size: int, focal_px: float) -> NDArray[np.float64]:
    """Normalised image-plane coordinate of each pixel centre along one axis: (c - size/2) / f."""
    return (np.arange(size, dtype=np.float64) + 0.5 - size / 2.0) / focal_px


def _corner_bounds(cam: UavCamera, z: float) -> tuple[float, float, float, float]:
    """Bounding box (OpenCV index space) of the rays at height z (extreme at the corners)."""
    xs, ys = [], []
    for x0, kx, y0, ky in _corner_rays(cam):
        xs.append(x0 + kx * z)
        ys.append(y0 + ky * z)
    return min(xs), min(ys), max(xs), max(ys)


def _corner_rays(cam: UavCamera) -> list[tuple[float, float, float, float]]:
    """(x0, kx, y0, ky) of the four corner pixels' rays (see ``_cast_kernel``)."""
    a = _pixel_axis(cam.size, cam.focal_px)
    (r0, r1, r2), (c0, c1, c2), g = cam.R.tolist(), cam.center.tolist(), cam.gsd
    rays = []
    for ai in (float(a[0]), float(a[-1])):
        for bi in (float(a[0]), float(a[-1])):
            d = [ai * r0[k] + bi * r1[k] + r2[k] for k in range(3)]
            kx, ky = d[0] / d[2] / g, -d[1] / d[2] / g
            rays.append((cam.u + c0 / g - 0.5 - kx * c2, kx, cam.v - c1 / g - 0.5 - ky * c2, ky))
    return rays


def _height_range(
    dsm: F32, cam: UavCamera, z_lo: float, z_hi: float
) -> tuple[float, float, tuple[int, int, int, int]]:
    """Lowest and highest DSM value in the box (x0, y0, x1, y1 in pixels, clipped to the
    DSM) the rays cross between heights z_lo and z_hi, and the box."""
    h, w = dsm.shape
    boxes = [_corner_bounds(cam, z_lo), _corner_bounds(cam, z_hi)]
    x0 = max(math.floor(min(b[0] for b in boxes)) - 1, 0)
    y0 = max(math.floor(min(b[1] for b in boxes)) - 1, 0)
    x1 = min(math.ceil(max(b[2] for b in boxes)) + 2, w)
    y1 = min(math.ceil(max(b[3] for b in boxes)) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return z_lo, z_lo, (0, 0, 0, 0)
    lo, hi = cv2.minMaxLoc(dsm[y0:y1, x0:x1])[:2]
    return float(lo), float(hi), (x0, y0, x1, y1)


@kernel
def _tiles(dsm: F32, x0: int, y0: int, x1: int, y1: int, floor: np.float32) -> tuple[F32, F32]:
    """dsm[y0:y1, x0:x1] cut into BLOCK x BLOCK tiles (``tiles[bj, bi]``, padded with
    ``floor``), each stored contiguously so a ray's look-ups stay in cache, and the highest
    column of each tile."""
    nby, nbx = (y1 - y0 + BLOCK - 1) // BLOCK, (x1 - x0 + BLOCK - 1) // BLOCK
    tiles = np.full((nby, nbx, BLOCK, BLOCK), floor, np.float32)
    top = np.full((nby, nbx), floor, np.float32)
    for r in range(y0, y1):
        br, rr = (r - y0) // BLOCK, (r - y0) % BLOCK
        for c in range(x0, x1):
            bc, cc = (c - x0) // BLOCK, (c - x0) % BLOCK
            h = dsm[r, c]
            tiles[br, bc, rr, cc] = h
            if h > top[br, bc]:
                top[br, bc] = h
    return tiles, top


@inline
def _exit(cell: int, size: float, p: float, inv: float, d: float) -> float:
    """Parameter at which a point at position p, moving d (1 / inv = |d|) per unit, leaves
    grid cell ``cell`` of cells ``size`` long (inf when it does not move)."""
    if d > 0:
        return ((cell + 1) * size - p) * inv
    if d < 0:
        return (p - cell * size) * inv
    return math.inf


@kernel
def _cast_kernel(
    tiles: F32, bmax: F32, origin: F64, axis: F64, rot: F64, centre: F64, gsd: float, u: float,
    v: float, top: float, z_bot: float, flat: bool, mx: F32, my: F32, zh: F32, dist: F32,
    wall: NDArray[np.uint8],
) -> None:  # fmt: skip
    """Every pixel's ray traced into the DSM tiles (or onto the plane z_bot when ``flat``);
    fills the output arrays.

    Pixels of even row and column are traced first. A pixel between traced ones that all hit
    roofs (or ground) of one height, and whose ray meets a column of that height at that
    height, is taken to hit it (an object narrower than two pixels' ray spacing could hide
    between them); every other pixel is traced. Everything is written out in this one
    function: a call to a compiled helper taking arrays costs more than the work (numba
    counts the references to them, atomically).
    """
    n = axis.size
    col = np.empty((n, n), np.float32)  # height of the column each ray hit
    side = np.zeros((n, n), np.bool_)  # the ray entered that column from the side
    nby, nbx = bmax.shape
    span_x, span_y = nbx * BLOCK, nby * BLOCK
    t_end = top - z_bot  # a ray is at height top - t; by t_end it is on the floor
    r00, r01, r02, cz = rot[0, 0], rot[0, 1], rot[0, 2], centre[2]
    ox = u + centre[0] / gsd - 0.5 - origin[0]  # tile index of the camera's ground point
    oy = v - centre[1] / gsd - 0.5 - origin[1]
    for phase in range(2):
        for i in range(n):
            b = axis[i]
            e0, e1, e2 = (
                b * rot[1, 0] + rot[2, 0],
                b * rot[1, 1] + rot[2, 1],
                b * rot[1, 2] + rot[2, 2],
            )
            for j in range(n):
                if ((i | j) & 1) != phase:  # even row and column first
                    continue
                # The ray: at height z at tile index (x0 + kx z, y0 + ky z).
                a = axis[j]
                d0, d1, d2 = a * r00 + e0, a * r01 + e1, a * r02 + e2
                inv = 1.0 / (d2 * gsd)
                kx, ky = d0 * inv, -d1 * inv
                x0, y0 = ox - kx * cz, oy - ky * cz
                z = z_bot if flat else math.nan
                if not flat and phase:  # on the plateau its traced neighbours hit?
                    i0, j0 = i - (i & 1), j - (j & 1)
                    i1, j1 = i0 + 2 * (i & 1), j0 + 2 * (j & 1)
                    if i1 < n and j1 < n:
                        hh = col[i0, j0]
                        same = col[i0, j1] == hh and col[i1, j0] == hh and col[i1, j1] == hh
                        if same and not (side[i0, j0] or side[i0, j1] or side[i1, j0]
                                         or side[i1, j1]):  # fmt: skip
                            c = math.floor(x0 + kx * hh + 0.5)
                            r = math.floor(y0 + ky * hh + 0.5)
                            inside = 0 <= c < span_x and 0 <= r < span_y
                            below = (
                                tiles[r // BLOCK, c // BLOCK, r % BLOCK, c % BLOCK]
                                if inside
                                else z_bot
                            )
                            if below == hh:
                                z = float(hh)
                                col[i, j] = hh
                on_wall = False
                if math.isnan(z):  # trace: blocks, then the cells of blocks it may hit
                    px, py = x0 + kx * top + 0.5, y0 + ky * top + 0.5  # cell = floor(p)
                    dx, dy = -kx, -ky
                    ix, iy = 1.0 / abs(dx), 1.0 / abs(dy)
                    sx, sy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
                    bi, bj = math.floor(px / BLOCK), math.floor(py / BLOCK)
                    tnx, tny = _exit(bi, BLOCK, px, ix, dx), _exit(bj, BLOCK, py, iy, dy)
                    dtx, dty = BLOCK * ix, BLOCK * iy
                    t = 0.0
                    h = z_bot
                    enter = False
                    while math.isnan(z):
                        t_out = min(tnx, tny, t_end)
                        inside = 0 <= bi < nbx and 0 <= bj < nby
                        m = bmax[bj, bi] if inside else z_bot
                        if top - t_out <= m or t_out >= t_end:
                            lo_i, lo_j = bi * BLOCK, bj * BLOCK
                            ci = min(max(math.floor(px + dx * t), lo_i), lo_i + BLOCK - 1)
                            cj = min(max(math.floor(py + dy * t), lo_j), lo_j + BLOCK - 1)
                            fnx, fny = _exit(ci, 1.0, px, ix, dx), _exit(cj, 1.0, py, iy, dy)
                            tt = t
                            while True:
                                c_out = min(fnx, fny, t_out)
                                if inside:
                                    li = min(max(ci - lo_i, 0), BLOCK - 1)
                                    lj = min(max(cj - lo_j, 0), BLOCK - 1)
                                    h = tiles[bj, bi, lj, li]
                                else:
                                    h = z_bot
                                if top - c_out <= h or c_out >= t_end:
                                    enter = top - tt <= h
                                    z = top - tt if enter else float(h)
                                    break
                                if c_out >= t_out:
                                    break
                                tt = c_out
                                if fnx <= fny:
                                    ci += sx
                                    fnx += ix
                                else:
                                    cj += sy
                                    fny += iy
                        t = t_out
                        if tnx <= tny:
                            bi += sx
                            tnx += dtx
                        else:
                            bj += sy
                            tny += dty
                    col[i, j], side[i, j] = h, enter
                    on_wall = enter and h - z > WALL_M
                x, y = x0 + kx * z + origin[0], y0 + ky * z + origin[1]
                if on_wall:  # half a pixel further from the camera: the column's top edge
                    s = 0.5 / (math.sqrt(kx * kx + ky * ky) + 1e-12)
                    x, y = x - kx * s, y - ky * s
                mx[i, j], my[i, j], zh[i, j] = x, y, z
                dist[i, j] = (cz - z) * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) / -d2
                wall[i, j] = on_wall


def cast(dsm: F32 | None, cam: UavCamera, dsm_max: float) -> Hits:
    """Every pixel's first surface hit over ``dsm`` (None: flat ground at ``cam.ground_m``);
    ``dsm_max`` is the DSM's highest value (bounds the height range searched)."""
    size = cam.size
    mx, my, zh, dist = (np.empty((size, size), np.float32) for _ in range(4))
    wall = np.empty((size, size), np.uint8)
    flat = dsm is None
    z_bot = z_top = cam.ground_m
    box = np.zeros(4, np.int64)
    if dsm is not None:
        z_bot, z_top, _ = _height_range(dsm, cam, cam.ground_m, max(dsm_max, cam.ground_m))
        z_bot, z_top, b = _height_range(dsm, cam, min(z_bot, cam.ground_m), z_top)
        box[:] = b
        flat = z_top - z_bot < FLAT_M
    if flat or dsm is None:
        tiles, bmax = np.zeros((1, 1, BLOCK, BLOCK), np.float32), np.zeros((1, 1), np.float32)
    else:
        x0, y0, x1, y1 = (int(k) for k in box)
        tiles, bmax = _tiles(
            np.ascontiguousarray(dsm, np.float32), x0, y0, x1, y1, np.float32(z_bot)
        )
    _cast_kernel(
        tiles, bmax, box[:2].astype(np.float64), _pixel_axis(size, cam.focal_px),
        np.ascontiguousarray(cam.R), np.asarray(cam.center, np.float64), float(cam.gsd),
        float(cam.u), float(cam.v), z_top + 0.01, float(z_bot), flat, mx, my, zh, dist, wall,
    )  # fmt: skip
    return Hits(mx, my, zh, dist, wall, z_bot, z_top)
