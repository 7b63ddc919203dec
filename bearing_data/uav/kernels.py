"""The renderer's compiled per-pixel loops (numba): the DSM tiling and ray cast of
:mod:`.raycast`, the sun-ray shadow march and the finishing pass of :mod:`.render`.

They live apart so that numba (about 50 MB of memory and 0.1 s per process) is imported only
by a process that renders a UAV view: ``raycast.cast`` and ``render.render_view`` import this
module when first called, and a satellite-view build or a CLI command that renders nothing
never loads it. The constants below are compiled into the loops.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from bearing_data.uav.jit import inline, kernel

__all__ = ["BLOCK", "WALL_M", "cast_kernel", "dsm_tiles", "finish_kernel", "shadow_kernel"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]

#: Side (cells) of the blocks whose highest column lets a ray skip them.
BLOCK = 8
#: A hit on a column's side this much (m) below its top is on a wall.
WALL_M = 0.1


@kernel
def dsm_tiles(dsm: F32, x0: int, y0: int, x1: int, y1: int, floor: np.float32) -> tuple[F32, F32]:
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
def cast_kernel(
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


@kernel
def shadow_kernel(
    dsm: F32, mx: F32, my: F32, zh: F32, sx: float, sy: float, dz: float, steps: int,
    z_bot: float, z_max: float, out: F32,
) -> None:  # fmt: skip
    """1 on the half-resolution pixels (every other row and column) whose hit sees the DSM
    above it within ``steps`` sun-ray steps of ``dz`` metres (ground step (sx, sy) px per m)."""
    h, w = dsm.shape
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            x, y, z = mx[2 * i, 2 * j], my[2 * i, 2 * j], zh[2 * i, 2 * j] + 0.3
            blocked = 0.0
            for k in range(1, steps + 1):
                rise = k * dz
                if z + rise >= z_max:
                    break  # above every column of the DSM: nothing left to block the sun
                c = math.floor(x + sx * rise + 0.5)
                r = math.floor(y + sy * rise + 0.5)
                top = dsm[r, c] if 0 <= r < h and 0 <= c < w else z_bot
                if top - rise > z:
                    blocked = 1.0
                    break
            out[i, j] = blocked


@kernel
def finish_kernel(
    img: U8, wall: U8, facade: float, mask: F32, strength: float, dist: F32, haze: float,
    air: NDArray[np.float64], lut: U8,
) -> None:  # fmt: skip
    """In place, every pixel of the sampled view: wall (``facade``) and shadow shade (sky-lit:
    red darkens most, blue least), haze towards ``air`` with the distance, rounded once, then the
    exposure / white-balance / gamma table."""
    has_mask = mask.shape[0] > 0
    for i in range(img.shape[0]):
        for j in range(img.shape[1]):
            shade = facade if wall[i, j] else 1.0
            if has_mask:
                shade *= 1.0 - strength * mask[i, j]
            t = math.exp(-haze * dist[i, j] * 1e-3) if haze > 0 else 1.0
            if shade == 1.0 and t == 1.0:
                for k in range(3):
                    img[i, j, k] = lut[img[i, j, k], k]
                continue
            dark = 1.0 - shade
            for k in range(3):
                tint = 0.9 if k == 0 else (0.95 if k == 1 else 1.0)
                v = img[i, j, k] * (1.0 - tint * dark) * t + air[k] * (1.0 - t)
                img[i, j, k] = lut[min(max(int(v + 0.5), 0), 255), k]
