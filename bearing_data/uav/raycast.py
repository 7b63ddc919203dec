"""Casting a UAV view's rays into a DSM: the first surface hit of every pixel's ray.

The DSM is a field of square columns (pixel (r, c) is a column of height ``dsm[r, c]`` over
OpenCV index square [c - 0.5, c + 0.5) x [r - 0.5, r + 0.5); off the DSM the ground is the lowest
height under the view). Every pixel's ray is traced exactly through it, one compiled loop per
ray (``kernels.cast_kernel``), from just above the highest DSM value under the view down to the
lowest:

1. **Blocks** — the ray walks the grid of ``surface.BLOCK`` x ``surface.BLOCK`` cell blocks it
   crosses (a 2-D DDA); a block whose highest column (``Surface.bmax``, computed once per DSM)
   stays below the ray all the way across is skipped.
2. **Cells** — in any other block the ray walks the cells it crosses, in order, from where it
   is down to the block's highest column (no column of the block is reached before); the first
   column the ray is at or below when it leaves the cell is hit: on its roof (the ray was above
   it when it entered) at the roof's height, or on its side (it entered below the top) where it
   entered, so a tall object occludes what lies behind it. No step size, no bisection: the hit
   is exact up to rounding.
3. **Walls** — a hit on a column's side more than ``kernels.WALL_M`` below its top is a wall
   facing the camera; its colour is taken from the column's top edge (half a pixel further along
   the ray).

No ray starts higher than it must: each 16 x 16 pixel tile's rays (``kernels.CAST_TILE``)
start just above the highest block under the box their tile's corner rays sweep from the top
down to the lowest column, so a ray under low roofs skips the blocks above them at once
(bit for bit the hits of starting at the top: ``tests/uav/test_uav_raycast.py``); where that
column is the lowest under the view, the tile sees level ground and its rays are not traced.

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

import numpy as np
from numpy.typing import NDArray

from bearing_data.uav.camera import UavCamera
from bearing_data.uav.surface import Surface

__all__ = ["FLAT_M", "RENDERER_VERSION", "Hits", "cast"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

#: Version of the renderer's output, recorded with every rendered view (``renderer.version``):
#: bumped whenever the pixels a given pose, DSM and draw render to change. Records without it
#: were made by version 1 (the stepped ray march of the first releases); version 2 traces every
#: ray exactly through the DSM's columns and samples, shades and hazes in one compiled pass;
#: version 3 samples at 1/32 pixel (OpenCV's fixed-point maps), bounds the
#: height range by the DSM's blocks and computes the haze's exponential in IEEE arithmetic.
RENDERER_VERSION = 3
#: Height differences (m) below which the surface under a view counts as flat.
FLAT_M = 0.05


@dataclass(frozen=True)
class Hits:
    """Where every pixel's ray meets the surface.

    ``mx, my``: OpenCV index coordinates in the city image to take the pixel's colour from;
    ``z``: height of the hit (m); ``dist_m``: camera-to-hit distance (m); ``wall``: 1 where the
    hit is on a wall; ``z_bot, z_top``: lowest and highest DSM value under the view (bounds, to
    a block); ``box``: the DSM pixels (x0, y0, x1, y1) every ray stays in ((0, 0, 0, 0) over
    flat ground).
    """

    mx: F32
    my: F32
    z: F32
    dist_m: F32
    wall: NDArray[np.uint8]
    z_bot: float
    z_top: float
    box: tuple[int, int, int, int]


#: What the cast is given over flat ground (it reads no column).
_FLAT = Surface.of(np.zeros((1, 1), np.float32))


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
    surface: Surface, cam: UavCamera, z_lo: float, z_hi: float
) -> tuple[float, float, tuple[int, int, int, int]]:
    """Lowest and highest column (to a block) in the box (x0, y0, x1, y1 in pixels, clipped
    to the DSM) that the rays cross between heights z_lo and z_hi, and the box."""
    h, w = surface.rows, surface.cols
    boxes = [_corner_bounds(cam, z_lo), _corner_bounds(cam, z_hi)]
    x0 = max(math.floor(min(b[0] for b in boxes)) - 1, 0)
    y0 = max(math.floor(min(b[1] for b in boxes)) - 1, 0)
    x1 = min(math.ceil(max(b[2] for b in boxes)) + 2, w)
    y1 = min(math.ceil(max(b[3] for b in boxes)) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return z_lo, z_lo, (0, 0, 0, 0)
    return (*surface.height_range(x0, y0, x1, y1), (x0, y0, x1, y1))


def _view_range(
    surface: Surface | None, cam: UavCamera
) -> tuple[float, float, tuple[int, int, int, int], bool]:
    """Lowest and highest column under the view (to a block), the DSM box its rays stay in,
    and whether the ground there is flat (or there is no DSM: flat at ``cam.ground_m``)."""
    if surface is None:
        return cam.ground_m, cam.ground_m, (0, 0, 0, 0), True
    z_bot, z_top, _ = _height_range(surface, cam, cam.ground_m, max(surface.top, cam.ground_m))
    z_bot, z_top, box = _height_range(surface, cam, min(z_bot, cam.ground_m), z_top)
    return z_bot, z_top, box, z_top - z_bot < FLAT_M


def _run_cast(
    s: Surface, bmax: F32, cam: UavCamera, z_bot: float, z_top: float, flat: bool
) -> tuple[F32, F32, F32, F32, NDArray[np.uint8]]:
    """The cast kernel over ``s`` with block maxima ``bmax``: (mx, my, z, dist, wall)."""
    from bearing_data.uav import kernels  # numba, loaded by the first render only

    size = cam.size
    mx, my, zh, dist = (np.empty((size, size), np.float32) for _ in range(4))
    wall = np.empty((size, size), np.uint8)
    kernels.cast_kernel(
        s.heights, s.rows, s.cols, bmax, _pixel_axis(size, cam.focal_px),
        np.ascontiguousarray(cam.R), np.asarray(cam.center, np.float64), float(cam.gsd),
        float(cam.u), float(cam.v), z_top + 0.01, float(z_bot), flat, mx, my, zh, dist, wall,
    )  # fmt: skip
    return mx, my, zh, dist, wall


def cast(surface: Surface | None, cam: UavCamera) -> Hits:
    """Every pixel's first surface hit over ``surface`` (None: flat ground at
    ``cam.ground_m``)."""
    z_bot, z_top, box, flat = _view_range(surface, cam)
    s = _FLAT if flat or surface is None else surface
    return Hits(*_run_cast(s, s.bmax, cam, z_bot, z_top, flat), z_bot, z_top, box)
