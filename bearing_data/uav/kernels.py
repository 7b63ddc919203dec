"""The renderer's compiled per-pixel loops (numba): the ray cast of :mod:`.raycast`, the
sun-ray shadow march and the finishing pass of :mod:`.render`.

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
from bearing_data.uav.surface import BLOCK

__all__ = ["CAST_TILE", "SHADOW_TILE", "WALL_M", "cast_kernel", "finish_kernel", "shadow_kernel"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]

#: A hit on a column's side this much (m) below its top is on a wall.
WALL_M = 0.1
#: Below this exponent the haze transmittance is 0 (exp(-40) = 4e-18 changes no 8-bit value).
_EXP_FLOOR = -40.0
#: Side (pixels) of the view tiles whose rays start at the tile's own highest column (cast),
#: and of the half-resolution tiles whose sun rays stop at theirs (shadows).
CAST_TILE = 16
SHADOW_TILE = 8
#: Height (m) above the highest column at which a ray starts.
_CLEAR_M = 0.01


@inline
def _exp_neg(a: float) -> float:
    """exp(a) for a <= 0 in IEEE arithmetic only (no libm), so it is the same everywhere and
    cheap: exp(a / 128) by its Taylor series to degree 11, squared 7 times (relative error
    below 1e-12 down to _EXP_FLOOR, below which it is 0)."""
    if a < _EXP_FLOOR:
        return 0.0
    r = a * 0.0078125
    p = 1.0 / 39916800.0
    for k in (3628800.0, 362880.0, 40320.0, 5040.0, 720.0, 120.0, 24.0, 6.0, 2.0, 1.0, 1.0):
        p = p * r + 1.0 / k
    for _ in range(7):
        p *= p
    return p


@inline
def _exit(cell: int, size: float, p: float, inv: float, d: float) -> float:
    """Parameter at which a point at position p, moving d (1 / inv = |d|) per unit, leaves
    grid cell ``cell`` of cells ``size`` long (inf when it does not move)."""
    if d > 0:
        return ((cell + 1) * size - p) * inv
    if d < 0:
        return (p - cell * size) * inv
    return math.inf


@inline
def _block_max(bmax: F32, x0: float, x1: float, y0: float, y1: float, floor: float) -> float:
    """The highest of ``floor`` and every block of ``bmax`` holding a cell (index ``floor(x +
    0.5)``, one cell more each side for rounding) of the box [x0, x1] x [y0, y1] (OpenCV index
    coordinates); blocks off the grid hold no column above ``floor``."""
    nby, nbx = bmax.shape
    bx0 = max((math.floor(x0 + 0.5) - 1) // BLOCK, 0)
    bx1 = min((math.floor(x1 + 0.5) + 1) // BLOCK, nbx - 1)
    by0 = max((math.floor(y0 + 0.5) - 1) // BLOCK, 0)
    by1 = min((math.floor(y1 + 0.5) + 1) // BLOCK, nby - 1)
    m = floor
    for bj in range(by0, by1 + 1):
        for bi in range(bx0, bx1 + 1):
            m = max(m, bmax[bj, bi])
    return m


@inline
def _row(b: float, rot: F64) -> tuple[float, float, float]:
    """The part of a ray's direction that its pixel row fixes (image-plane ordinate b)."""
    return b * rot[1, 0] + rot[2, 0], b * rot[1, 1] + rot[2, 1], b * rot[1, 2] + rot[2, 2]


@inline
def _ray(
    a: float, row: tuple[float, float, float], rot: F64, gsd: float
) -> tuple[float, float, float, float, float]:
    """A pixel's ray (abscissa a in its row): direction (d0, d1, d2) and ground slopes (kx,
    ky), index pixels per metre of height."""
    d0, d1, d2 = a * rot[0, 0] + row[0], a * rot[0, 1] + row[1], a * rot[0, 2] + row[2]
    inv = 1.0 / (d2 * gsd)
    return d0, d1, d2, d0 * inv, -d1 * inv


@inline
def _tile_starts(
    bmax: F32, axis: F64, rot: F64, gsd: float, ox: float, oy: float, cz: float, top: float,
    z_bot: float, flat: bool,
) -> tuple[F64, NDArray[np.bool_]]:  # fmt: skip
    """Per ``CAST_TILE`` x ``CAST_TILE`` pixel tile: the height its rays start at (just above
    the highest block under the box its corner rays sweep from ``top`` down to ``z_bot``), and
    whether that block is at ``z_bot`` (level ground: every column the rays reach is there).
    Over ``flat`` ground no ray is traced: every tile starts at ``top``."""
    n = axis.size
    nt = -(-n // CAST_TILE)
    start = np.full((nt, nt), top)
    level = np.zeros((nt, nt), np.bool_)
    for ti in range(0 if flat else nt):
        for tj in range(nt):
            xlo, xhi, ylo, yhi = math.inf, -math.inf, math.inf, -math.inf
            down = True
            for b in (axis[ti * CAST_TILE], axis[min(ti * CAST_TILE + CAST_TILE, n) - 1]):
                row = _row(b, rot)
                for a in (axis[tj * CAST_TILE], axis[min(tj * CAST_TILE + CAST_TILE, n) - 1]):
                    _, _, d2, kx, ky = _ray(a, row, rot, gsd)
                    down = down and d2 < 0
                    for zz in (top, z_bot):
                        xx, yy = ox + kx * (zz - cz), oy + ky * (zz - cz)
                        xlo, xhi = min(xlo, xx), max(xhi, xx)
                        ylo, yhi = min(ylo, yy), max(yhi, yy)
            if down:  # else the box need not hold the rays between the corners
                m = _block_max(bmax, xlo, xhi, ylo, yhi, z_bot)
                start[ti, tj] = min(top, m + _CLEAR_M)
                level[ti, tj] = m <= z_bot
    return start, level


@kernel
def cast_kernel(
    dsm: F32, rows: int, cols: int, bmax: F32, axis: F64, rot: F64, centre: F64, gsd: float,
    u: float, v: float, top: float, z_bot: float, flat: bool, mx: F32, my: F32, zh: F32,
    dist: F32,
    wall: NDArray[np.uint8],
) -> None:  # fmt: skip
    """Every pixel's ray traced into the columns of ``dsm`` (``Surface.heights``: the DSM's
    ``rows`` x ``cols`` in a padded buffer), skipping blocks by ``bmax`` (or onto the plane z_bot
    when ``flat``); columns off the DSM are at z_bot. Fills the output arrays.

    A ray starts just above the highest column its ``CAST_TILE`` x ``CAST_TILE`` pixel tile
    can reach (the blocks under the box of the tile's corner rays from ``top`` down to
    ``z_bot``: every ray of the tile lies between them), not at ``top``: the blocks it skips
    that way are the ones it would have skipped one by one. Where that highest column is the
    lowest under the view (``z_bot``: level ground, such as a synthetic city's streets, water
    or filled nodata), every ray of the tile hits the ground and none is traced.

    Pixels of even row and column are traced first. A pixel between traced ones that all hit
    roofs (or ground) of one height, and whose ray meets a column of that height at that
    height, is taken to hit it (an object narrower than two pixels' ray spacing could hide
    between them); every other pixel is traced. Everything is written out in this one
    function: a call to a compiled helper taking arrays costs more than the work (numba
    counts the references to them, atomically).
    """
    n = axis.size
    # height of the column each ray hit; NaN where it entered it from the side, so that one
    # comparison says both "the same height" and "all on roofs"
    col = np.empty((n, n), np.float32)
    nby, nbx = bmax.shape
    t_end = top - z_bot  # a ray is at height top - t; by t_end it is on the floor
    cz = centre[2]
    ox = u + centre[0] / gsd - 0.5  # index coordinates of the camera's ground point
    oy = v - centre[1] / gsd - 0.5
    # A row's rays, set up in a loop of its own that compiles to vector instructions (the
    # same operations in the same order as one ray at a time, so the same bits).
    row_kx, row_ky, row_x0, row_y0 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    row_norm, row_down = np.empty(n), np.empty(n)
    # where each pixel tile's rays start, and the tiles that see only level ground
    start, level = _tile_starts(bmax, axis, rot, gsd, ox, oy, cz, top, z_bot, flat)
    for phase in range(2):
        for i in range(n):
            if phase == 0 and i & 1:  # no pixel of an odd row is traced first
                continue
            row = _row(axis[i], rot)
            for j in range(n):
                d0, d1, d2, kx, ky = _ray(axis[j], row, rot, gsd)
                row_kx[j], row_ky[j], row_x0[j], row_y0[j] = kx, ky, ox - kx * cz, oy - ky * cz
                row_norm[j], row_down[j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), -d2
            for j in range(n):
                if ((i | j) & 1) != phase:  # even row and column first
                    continue
                # The ray: at height z at tile index (x0 + kx z, y0 + ky z).
                kx, ky, x0, y0 = row_kx[j], row_ky[j], row_x0[j], row_y0[j]
                z = z_bot if flat else math.nan
                if not flat and level[i // CAST_TILE, j // CAST_TILE]:  # the ground, untraced
                    z = z_bot
                    col[i, j] = z_bot
                elif not flat and phase:  # on the plateau its traced neighbours hit?
                    i0, j0 = i - (i & 1), j - (j & 1)
                    i1, j1 = i0 + 2 * (i & 1), j0 + 2 * (j & 1)
                    if i1 < n and j1 < n:
                        hh = col[i0, j0]
                        same = col[i0, j1] == hh and col[i1, j0] == hh and col[i1, j1] == hh
                        if same:
                            c = math.floor(x0 + kx * hh + 0.5)
                            r = math.floor(y0 + ky * hh + 0.5)
                            inside = 0 <= c < cols and 0 <= r < rows
                            below = dsm[r, c] if inside else z_bot
                            if below == hh:
                                z = float(hh)
                                col[i, j] = hh
                on_wall = False
                if math.isnan(z):  # trace: blocks, then the cells of blocks it may hit
                    px, py = x0 + kx * top + 0.5, y0 + ky * top + 0.5  # cell = floor(p)
                    dx, dy = -kx, -ky
                    ix, iy = 1.0 / abs(dx), 1.0 / abs(dy)
                    sx, sy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
                    t = top - start[i // CAST_TILE, j // CAST_TILE]
                    bi = math.floor((px + dx * t) / BLOCK)
                    bj = math.floor((py + dy * t) / BLOCK)
                    tnx, tny = _exit(bi, BLOCK, px, ix, dx), _exit(bj, BLOCK, py, iy, dy)
                    dtx, dty = BLOCK * ix, BLOCK * iy
                    h = z_bot
                    enter = False
                    while math.isnan(z):
                        t_out = min(tnx, tny, t_end)
                        inside = 0 <= bi < nbx and 0 <= bj < nby
                        m = bmax[bj, bi] if inside else z_bot
                        if top - t_out <= m or t_out >= t_end:
                            lo_i, lo_j = bi * BLOCK, bj * BLOCK
                            whole = inside and lo_i + BLOCK <= cols and lo_j + BLOCK <= rows
                            # no column of the block is reached before the ray is down to m
                            ts = min(max(t, top - m), t_out)
                            ci = min(max(math.floor(px + dx * ts), lo_i), lo_i + BLOCK - 1)
                            cj = min(max(math.floor(py + dy * ts), lo_j), lo_j + BLOCK - 1)
                            fnx, fny = _exit(ci, 1.0, px, ix, dx), _exit(cj, 1.0, py, iy, dy)
                            tt = t
                            if ts > t:  # where the ray entered that cell
                                ex = fnx - ix if dx != 0 else -math.inf
                                ey = fny - iy if dy != 0 else -math.inf
                                tt = max(t, ex, ey)
                            while True:
                                c_out = min(fnx, fny, t_out)
                                li = min(max(ci, lo_i), lo_i + BLOCK - 1)
                                lj = min(max(cj, lo_j), lo_j + BLOCK - 1)
                                if whole or (inside and li < cols and lj < rows):
                                    h = dsm[lj, li]
                                else:  # off the DSM (or the unfilled part of an edge block)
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
                    col[i, j] = math.nan if enter else h
                    on_wall = enter and h - z > WALL_M
                x, y = x0 + kx * z, y0 + ky * z
                if on_wall:  # half a pixel further from the camera: the column's top edge
                    s = 0.5 / (math.sqrt(kx * kx + ky * ky) + 1e-12)
                    x, y = x - kx * s, y - ky * s
                mx[i, j], my[i, j], zh[i, j] = x, y, z
                dist[i, j] = (cz - z) * row_norm[j] / row_down[j]
                wall[i, j] = on_wall


@kernel
def shadow_kernel(
    dsm: F32, rows: int, cols: int, bmax: F32, mx: F32, my: F32, zh: F32, sx: float, sy: float,
    dz: float, steps: int, z_bot: float, z_max: float, out: F32,
) -> None:  # fmt: skip
    """1 on the half-resolution pixels (every other row and column) whose hit sees the DSM
    above it within ``steps`` sun-ray steps of ``dz`` metres (ground step (sx, sy) px per m).

    A sun ray stops once above every column it can still reach: ``z_max``, or lower, the
    highest block (``bmax``) under its ``SHADOW_TILE`` x ``SHADOW_TILE`` tile's hits stretched
    towards the sun by the longest march (the same mask, fewer steps)."""
    n0, n1 = out.shape
    reach = steps * dz
    ex0, ex1 = min(sx * reach, 0.0), max(sx * reach, 0.0)
    ey0, ey1 = min(sy * reach, 0.0), max(sy * reach, 0.0)
    for ti in range(0, n0, SHADOW_TILE):
        for tj in range(0, n1, SHADOW_TILE):
            i1, j1 = min(ti + SHADOW_TILE, n0), min(tj + SHADOW_TILE, n1)
            xlo, xhi, ylo, yhi = math.inf, -math.inf, math.inf, -math.inf
            z_low = math.inf
            for i in range(ti, i1):
                for j in range(tj, j1):
                    x, y = mx[2 * i, 2 * j], my[2 * i, 2 * j]
                    xlo, xhi = min(xlo, x), max(xhi, x)
                    ylo, yhi = min(ylo, y), max(yhi, y)
                    z_low = min(z_low, zh[2 * i, 2 * j])
            z_stop = min(z_max, _block_max(bmax, xlo + ex0, xhi + ex1, ylo + ey0, yhi + ey1, z_bot))
            if z_low + 0.3 + dz >= z_stop:  # every sun ray of the tile stops at its first step
                out[ti:i1, tj:j1] = 0.0
                continue
            for i in range(ti, i1):
                for j in range(tj, j1):
                    x, y, z = mx[2 * i, 2 * j], my[2 * i, 2 * j], zh[2 * i, 2 * j] + 0.3
                    blocked = 0.0
                    for k in range(1, steps + 1):
                        rise = k * dz
                        if z + rise >= z_stop:
                            break  # above every column it can reach: nothing left to block the sun
                        c = math.floor(x + sx * rise + 0.5)
                        r = math.floor(y + sy * rise + 0.5)
                        top = dsm[r, c] if 0 <= r < rows and 0 <= c < cols else z_bot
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
    exposure / white-balance / gamma table.

    Row by row in separate passes (transmittance, shade, colour), so the first two compile to
    vector instructions."""
    has_mask = mask.shape[0] > 0
    n, m = img.shape[0], img.shape[1]
    trans = np.ones(m, np.float64)
    shade = np.empty(m, np.float64)
    for i in range(n):
        if haze > 0:
            for j in range(m):
                trans[j] = _exp_neg(-haze * dist[i, j] * 1e-3)
        for j in range(m):
            shade[j] = facade if wall[i, j] else 1.0
        if has_mask:
            for j in range(m):
                shade[j] *= 1.0 - strength * mask[i, j]
        for j in range(m):
            dark, t = 1.0 - shade[j], trans[j]
            for k in range(3):
                tint = 0.9 if k == 0 else (0.95 if k == 1 else 1.0)
                v = img[i, j, k] * (1.0 - tint * dark) * t + air[k] * (1.0 - t)
                img[i, j, k] = lut[min(max(int(v + 0.5), 0), 255), k]
