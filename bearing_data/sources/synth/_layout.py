"""City-scale layout on the coarse metre grid: districts, arterials, highway, water, sun.

Districts are cells of a domain-warped Voronoi diagram. Each district has a land use and
its own street grid (angle, block size, road width); arterial roads run along district
boundaries, so grids of different orientations meet at plausible junctions.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from ._fields import F32, F64, Frame, LocalFrame, fbm

_NO_ROAD_SPACING = 1.0e5  # grid spacing (m) used for districts without a street grid
FAR = np.float32(1.0e4)  # "infinitely far" distance for absent features (m)


class Use(IntEnum):
    """Land-use class of a district."""

    DOWNTOWN = 0
    RESIDENTIAL = 1
    INDUSTRIAL = 2
    PARK = 3
    FARMLAND = 4


# Per land use: block size u, block size v, road half-width, sidewalk (ranges, metres).
_GRID_RANGES: dict[Use, tuple[tuple[float, float], ...]] = {
    Use.DOWNTOWN: ((60, 110), (60, 110), (6, 9), (3, 5)),
    Use.RESIDENTIAL: ((45, 70), (90, 180), (3.5, 5), (1.5, 2.5)),
    Use.INDUSTRIAL: ((110, 220), (110, 220), (5, 7), (0.5, 1.5)),
    Use.PARK: ((1, 1), (1, 1), (0, 0), (0, 0)),
    Use.FARMLAND: ((180, 400), (180, 400), (2.5, 3.2), (0, 0)),
}


@dataclass(frozen=True)
class Districts:
    """Per-district parameters (arrays indexed by district id)."""

    use: NDArray[np.int64]
    angle: F64  # street-grid orientation (rad); u axis = (cos, sin) in image metres
    su: F64  # block pitch along u (m)
    sv: F64  # block pitch along v (m)
    ou: F64  # grid-line offset along u (m)
    ov: F64
    hw: F64  # grid road half-width (m)
    sw: F64  # sidewalk width (m)
    art_hw: F64  # half-width of the boundary arterial on this side (m)
    marked: NDArray[np.bool_]  # centre-line markings on grid roads
    crosswalk: NDArray[np.bool_]


@dataclass(frozen=True)
class Curve(LocalFrame):
    """Meandering centre line b = f(a) - f(0) in a frame rotated by ``angle`` at (ox, oy)."""

    amps: F64
    waves: F64
    phases: F64

    def distance(self, x: F32, y: F32) -> F32:
        """Approximate signed distance (m) from metre points to the centre line.

        Signed so that it stays smooth across the line and interpolates without a kink.
        """
        a, b = self.frame_coords(x, y)
        f = np.zeros_like(a)
        df = np.zeros_like(a)
        for amp, wave, phase in zip(self.amps, self.waves, self.phases, strict=True):
            k = np.float32(2 * math.pi / wave)
            f += np.float32(amp) * (np.sin(k * a + np.float32(phase)) - np.float32(math.sin(phase)))
            df += np.float32(amp) * k * np.cos(k * a + np.float32(phase))
        return np.asarray((b - f) / np.sqrt(1.0 + df * df), np.float32)


@dataclass(frozen=True)
class Layout:
    """Everything city-scale; coarse fields have ``frame.coarse_shape``."""

    frame: Frame
    districts: Districts
    label: NDArray[np.uint16]  # district id per coarse cell
    boundary: F32  # distance to the nearest district boundary (m)
    bisector: F32  # (rows, cols, 3): boundary line n_x, n_y, c with signed dist = q . n + c
    warped: F32  # (rows, cols, 2): domain-warped coordinates q the districts are cut in
    highway: F32  # signed distance to the highway centre line (m), FAR if none
    highway_hw: float
    highway_curve: Curve | None
    water: F32  # signed distance to water (m), negative inside
    path: F32  # signed distance to park footpaths (m), FAR outside parks
    clutter: F32  # unit noise controlling tree clusters
    clear: F32  # clearance from arterials, highway and water (m); objects need > 0
    sun_azimuth: float  # radians clockwise from north
    sun_elevation: float  # radians


def _random_curve(rng: np.random.Generator, frame: Frame, amp: float, wave: float) -> Curve:
    """A meandering line through a random point of the central part of the image."""
    ox = frame.width_m * rng.uniform(0.25, 0.75)
    oy = frame.height_m * rng.uniform(0.25, 0.75)
    angle = rng.uniform(0.0, math.pi)
    amps = np.array([amp * rng.uniform(0.5, 1.0), amp * rng.uniform(0.1, 0.25)])
    waves = np.array([wave * rng.uniform(0.7, 1.3), wave * rng.uniform(0.15, 0.3)])
    phases = rng.uniform(0.0, 2 * math.pi, 2)
    return Curve(ox, oy, angle, amps, waves, phases)


def _voronoi(
    qx: F32, qy: F32, seeds: F64, frame: Frame, reach: float
) -> tuple[NDArray[np.uint16], F32, F32]:
    """Nearest-seed label, distance to the cell boundary, and the nearest boundary line.

    The distance from a point of cell i to its (convex) cell's boundary is the minimum over
    seeds j of the distance to the bisector of (i, j). That bisector is returned as a line
    (n_x, n_y, c) with signed distance q . n + c, positive towards the seed of lower index,
    so its sign is consistent on both sides of the boundary. Each seed only touches cells
    within ``reach`` metres (the seeds form a jittered grid, so the relevant ones are near).
    """
    rows, cols = qx.shape

    def windows() -> Iterator[tuple[int, float, float, tuple[slice, slice]]]:
        for i, (sx, sy) in enumerate(seeds):
            c0, c1 = (max(0, min(cols, math.floor((sx + e) / frame.cell))) for e in (-reach, reach))
            r0, r1 = (max(0, min(rows, math.floor((sy + e) / frame.cell))) for e in (-reach, reach))
            if c0 < c1 and r0 < r1:
                yield i, float(sx), float(sy), np.s_[r0:r1, c0:c1]

    def sq_dist(sx: float, sy: float, win: tuple[slice, slice]) -> F32:
        return (qx[win] - np.float32(sx)) ** 2 + (qy[win] - np.float32(sy)) ** 2

    best = np.full(qx.shape, np.inf, np.float32)
    label = np.zeros(qx.shape, np.intp)
    for i, sx, sy, win in windows():
        d = sq_dist(sx, sy, win)
        closer = d < best[win]
        best[win] = np.where(closer, d, best[win])
        label[win] = np.where(closer, i, label[win])
    own = seeds[label].astype(np.float32)
    boundary = np.full(qx.shape, np.inf, np.float32)
    other = np.zeros(qx.shape, np.intp)
    for j, sx, sy, win in windows():
        sep = np.hypot(own[win][..., 0] - np.float32(sx), own[win][..., 1] - np.float32(sy))
        dist = (sq_dist(sx, sy, win) - best[win]) / np.maximum(2.0 * sep, np.float32(1e-3))
        closer = (dist < boundary[win]) & (label[win] != j)
        boundary[win] = np.where(closer, dist, boundary[win])
        other[win] = np.where(closer, j, other[win])
    lo, hi = seeds[np.minimum(label, other)], seeds[np.maximum(label, other)]
    diff = lo - hi
    sep = np.maximum(np.hypot(diff[..., 0], diff[..., 1]), 1e-3)
    normal = diff / sep[..., None]
    offset = ((hi**2).sum(-1) - (lo**2).sum(-1)) / (2.0 * sep)
    line = np.concatenate([normal, offset[..., None]], axis=-1).astype(np.float32)
    return label.astype(np.uint16), boundary, line


def _pick_uses(rng: np.random.Generator, seeds: F64, frame: Frame) -> NDArray[np.int64]:
    """Land use per seed: downtown near a random centre, farmland towards the outskirts."""
    centre = np.array([frame.width_m, frame.height_m]) * rng.uniform(0.3, 0.7, 2)
    radius = max(400.0, 0.5 * math.hypot(frame.width_m, frame.height_m))
    r = np.hypot(*(seeds - centre).T) / radius
    weights = np.stack(
        [
            4.0 * np.exp(-((r / 0.3) ** 2)),
            np.full_like(r, 1.6),
            np.full_like(r, 0.7),
            np.full_like(r, 0.5),
            2.5 * np.clip((r - 0.6) / 0.4, 0.0, 1.0),
        ],
        axis=1,
    )
    cdf = np.cumsum(weights / weights.sum(axis=1, keepdims=True), axis=1)
    draws = rng.random(len(seeds))
    return np.asarray(np.minimum((draws[:, None] > cdf).sum(axis=1), len(Use) - 1), np.int64)


def _districts(rng: np.random.Generator, uses: NDArray[np.int64]) -> Districts:
    """Draw street-grid parameters for every district from its land-use ranges."""
    n = len(uses)
    table = np.array([_GRID_RANGES[Use(u)] for u in uses])  # (n, 4, 2)
    vals = table[..., 0] + rng.random((n, 4)) * (table[..., 1] - table[..., 0])
    su, sv, hw, sw = vals.T
    park = uses == Use.PARK
    su = np.where(park, _NO_ROAD_SPACING, su)
    sv = np.where(park, _NO_ROAD_SPACING, sv)
    ou = np.where(park, 0.5 * _NO_ROAD_SPACING, rng.random(n) * su)
    ov = np.where(park, 0.5 * _NO_ROAD_SPACING, rng.random(n) * sv)
    art = rng.uniform(7.0, 10.0)
    art_hw = np.where(uses == Use.FARMLAND, 3.5, art)
    marked = (uses != Use.FARMLAND) & (uses != Use.PARK) & (hw >= 3.8)
    crosswalk = (uses == Use.DOWNTOWN) | ((uses == Use.RESIDENTIAL) & (rng.random(n) < 0.3))
    angle = rng.uniform(0.0, 0.5 * math.pi, n)
    return Districts(uses, angle, su, sv, ou, ov, hw, sw, art_hw, marked, crosswalk)


def build_layout(rng: np.random.Generator, frame: Frame) -> Layout:
    """Draw the whole city-scale layout from ``rng`` (metre-based, gsd independent)."""
    azimuth = rng.uniform(0.0, 2 * math.pi)
    elevation = math.radians(rng.uniform(25.0, 62.0))
    xs, ys = frame.coarse_xy()
    qx = np.broadcast_to(xs[None, :], frame.coarse_shape).astype(np.float32)
    qy = np.broadcast_to(ys[:, None], frame.coarse_shape).astype(np.float32)

    # Districts: jittered grid of seeds over the image plus a margin, domain-warped Voronoi.
    pitch = rng.uniform(260.0, 360.0)
    nx = max(2, math.ceil((frame.width_m + 2 * pitch) / pitch))
    ny = max(2, math.ceil((frame.height_m + 2 * pitch) / pitch))
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1).astype(np.float64)
    seeds = (cells + rng.random(cells.shape)) * pitch - pitch
    warp = 35.0
    wx = qx + np.float32(warp) * fbm(rng, frame, 250.0)
    wy = qy + np.float32(warp) * fbm(rng, frame, 250.0)
    label, boundary, bisector = _voronoi(wx, wy, seeds, frame, 3.0 * pitch + 2.0 * warp)
    uses = _pick_uses(rng, seeds, frame)
    districts = _districts(rng, uses)

    # Water: a river through the image, sometimes a lake; irregular soft shores.
    river = _random_curve(rng, frame, amp=rng.uniform(20.0, 80.0), wave=rng.uniform(300, 700))
    river_hw = rng.uniform(10.0, 30.0)
    water = np.abs(river.distance(qx, qy)) - np.float32(river_hw) + 3.0 * fbm(rng, frame, 60.0)
    if rng.random() < 0.5:
        cx, cy = rng.uniform(0.1, 0.9) * frame.width_m, rng.uniform(0.1, 0.9) * frame.height_m
        lake_r = rng.uniform(30.0, 90.0)
        lake = np.hypot(qx - cx, qy - cy) - lake_r * (1.0 + 0.25 * fbm(rng, frame, lake_r))
        water = np.minimum(water, lake)

    # Highway: an occasional long curved road crossing everything.
    curve: Curve | None = None
    highway = np.full(frame.coarse_shape, FAR, np.float32)
    highway_hw = rng.uniform(9.0, 13.0)
    if rng.random() < 0.55:
        curve = _random_curve(rng, frame, rng.uniform(30.0, 120.0), rng.uniform(600.0, 1500.0))
        highway = curve.distance(qx, qy)

    # Park footpaths: zero set of a smooth noise, converted to metres via its gradient.
    pn = fbm(rng, frame, 70.0, octaves=2)
    gy_, gx_ = np.gradient(pn, frame.cell)
    path = np.abs(pn) / np.maximum(np.hypot(gx_, gy_), 1e-4) - np.float32(1.2)
    path = np.where(uses[label] == Use.PARK, path, FAR).astype(np.float32)
    clutter = fbm(rng, frame, 45.0)

    art_hw = districts.art_hw[label]
    side = districts.sw[label] + 1.0
    clear = np.minimum.reduce(
        [boundary - art_hw - side, np.abs(highway) - highway_hw - 3.0, water - 2.5]
    ).astype(np.float32)
    return Layout(
        frame=frame,
        districts=districts,
        label=label,
        boundary=boundary,
        bisector=bisector,
        warped=np.ascontiguousarray(np.stack([wx, wy], axis=-1), np.float32),
        highway=highway.astype(np.float32),
        highway_hw=highway_hw,
        highway_curve=curve,
        water=water.astype(np.float32),
        path=path,
        clutter=clutter,
        clear=clear,
        sun_azimuth=azimuth,
        sun_elevation=elevation,
    )
