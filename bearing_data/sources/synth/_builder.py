"""Placement primitives shared by the land-use layouts: boxes, parcels, trees and cars.

Everything is in metres in the image frame; the ``Builder`` collects rows that the
rasteriser draws in insertion order. Random draws depend only on metre geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ._fields import F32, F64, LocalFrame
from ._layout import Layout, Use
from ._palette import CONTAINERS, CROPS, ROOFS, Materials, Palette


class Roof(IntEnum):
    """Roof shape of a box primitive."""

    FLAT = 0
    HIP = 1
    GABLE = 2
    TANK = 3  # round flat-topped storage tank; ``length`` is the diameter


# Column layout of ``Scene.boxes``.
BOX_COLS = ("cx", "cy", "length", "width", "angle", "height", "colour", "roof", "period", "bid")


@dataclass(frozen=True)
class Block(LocalFrame):
    """Buildable interior of a street block: local s axis along its longer side (length
    ``ls``), t across it (``lt``)."""

    district: int
    ls: float
    lt: float


class Builder:
    """Accumulates metre-space primitives; land-use layouts are built on top of it."""

    def __init__(self, layout: Layout, rng: np.random.Generator) -> None:
        self.lay = layout
        self.rng = rng
        self.pal = Palette()
        self.mat = Materials.create(rng, self.pal, len(layout.districts.use))
        self.roofs = {
            use: [v for c in cols for v in self.pal.variants(rng, c, 6, 0.1, 0.06)]
            for use, cols in ROOFS.items()
        }
        self.crops = [self.pal.variants(rng, c[0], 6, 0.08, 0.07) for c in CROPS]
        self.paved = self.pal.variants(rng, (128, 126, 120), 8, 0.1, 0.08)
        self.yard = self.pal.variants(rng, (150, 140, 120), 4, 0.1, 0.09)
        self.tank = self.pal.variants(rng, (200, 200, 196), 4, 0.06, 0.02)
        self.container = [v for c in CONTAINERS for v in self.pal.variants(rng, c, 3, 0.1, 0.04)]
        self.boxes: list[list[float]] = []
        self.bdistrict: list[int] = []
        self.parcels: list[F64] = []
        self.pdistrict: list[int] = []
        self.pattr: list[list[float]] = []
        self.trees: list[list[float]] = []
        self.cars: list[list[float]] = []

    # -- primitives -------------------------------------------------------------------------
    def roof_colour(self, use: Use) -> int:
        """A random roof colour variant of the land use's roof palette."""
        return self.pick(self.roofs[use])

    def pick(self, options: list[int] | tuple[int, ...]) -> int:
        """Uniformly chosen palette index."""
        return options[self.rng.integers(len(options))]

    def building(self, district: int) -> int:
        """Start a new building (all its boxes are kept or dropped together)."""
        self.bdistrict.append(district)
        return len(self.bdistrict) - 1

    def box(
        self,
        blk: Block,
        s: float,
        t: float,
        ls: float,
        lt: float,
        h: float,
        colour: int,
        roof: Roof,
        bid: int,
        period: float = 0.0,
    ) -> None:
        """Axis-aligned (in block frame) box centred at (s, t)."""
        x, y = blk.xy(s, t)
        self.boxes.append([x, y, ls, lt, blk.angle, h, colour, roof, period, bid])

    def clear(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> bool:
        """Whether a block-frame rectangle stays in its district, off arterials and water."""
        ss, ts = np.meshgrid([s0, 0.5 * (s0 + s1), s1], [t0, 0.5 * (t0 + t1), t1])
        c, n = math.cos(blk.angle), math.sin(blk.angle)
        x = blk.ox + ss.ravel() * c - ts.ravel() * n
        y = blk.oy + ss.ravel() * n + ts.ravel() * c
        fr = self.lay.frame
        inside = fr.sample_nearest(self.lay.label, x, y) == blk.district
        return bool(np.all(inside) and np.all(fr.sample(self.lay.clear, x, y) > 0.5))

    def fit(
        self, blk: Block, s0: float, s1: float, t0: float, t1: float
    ) -> tuple[float, float, float, float] | None:
        """The rectangle, or the first shrunken copy anchored at its centre or a corner,
        that is ``clear``; None if none is (keeps big buildings near arterials)."""
        if self.clear(blk, s0, s1, t0, t1):
            return s0, s1, t0, t1
        for frac in (0.75, 0.55):
            ls, lt = (s1 - s0) * frac, (t1 - t0) * frac
            for fs, ft in ((0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)):
                a = s0 + fs * (s1 - s0 - ls)
                b = t0 + ft * (t1 - t0 - lt)
                if self.clear(blk, a, a + ls, b, b + lt):
                    return a, a + ls, b, b + lt
        return None

    def rooftop(
        self, blk: Block, s: float, t: float, ls: float, lt: float, h: float, bid: int
    ) -> None:
        """A few HVAC units / stair houses on a flat roof."""
        for _ in range(self.rng.integers(0, 2 + int(ls * lt / 250))):
            a, b = self.rng.uniform(1.5, 5.0, 2)
            if ls < a + 3 or lt < b + 3:
                continue
            ds = self.rng.uniform(-(ls - a) / 2 + 1, (ls - a) / 2 - 1)
            dt = self.rng.uniform(-(lt - b) / 2 + 1, (lt - b) / 2 - 1)
            colour = self.mat.hvac[self.rng.integers(2)]
            self.box(
                blk, s + ds, t + dt, a, b, h + self.rng.uniform(1.2, 3.0), colour, Roof.FLAT, bid
            )

    def parcel(
        self,
        blk: Block,
        s0: float,
        s1: float,
        t0: float,
        t1: float,
        colour: int,
        stripe: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    ) -> None:
        """Ground polygon (field, lot, yard); stripe = (rel. angle, period, amp, line width).

        A line width of 0 gives a triangle-wave row texture, otherwise thin painted lines.
        """
        pts = [blk.xy(s, t) for s, t in ((s0, t0), (s1, t0), (s1, t1), (s0, t1))]
        self.parcels.append(np.array(pts, np.float64))
        self.pdistrict.append(blk.district)
        rel, period, amp, mode = stripe
        self.pattr.append([colour, blk.angle + rel, period, amp, mode])

    def parking(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> None:
        """Asphalt lot with stall lines and two rows of parked cars."""
        self.parcel(blk, s0, s1, t0, t1, self.mat.arterial, (0.0, 2.6, 1.4, 0.15))
        for t in (t0 + 2.5, t1 - 2.5):
            for s in np.arange(s0 + 1.3, s1 - 1.3, 2.6):
                if self.rng.random() < 0.55:
                    self.car(blk, float(s), t + self.rng.uniform(-0.2, 0.2), False)

    def tree(self, x: float, y: float, r: float, h: float) -> None:
        """One crown (lobes are added at the end)."""
        self.trees.append([x, y, r, h, self.mat.trees[self.rng.integers(len(self.mat.trees))]])

    def tree_row(self, blk: Block, t: float, spacing: float, r: float, h: float) -> None:
        """Street trees / hedgerow along a line of constant t, with random gaps."""
        for s in np.arange(self.rng.uniform(1, spacing), blk.ls - 1, spacing):
            if self.rng.random() < 0.85:
                x, y = blk.xy(float(s), t + self.rng.uniform(-0.3, 0.3))
                self.tree(x, y, r * self.rng.uniform(0.8, 1.2), h * self.rng.uniform(0.8, 1.2))

    def car(self, blk: Block, s: float, t: float, along_s: bool) -> None:
        """One car centred at block coordinates, heading along s or t."""
        x, y = blk.xy(s, t)
        angle = blk.angle + (0.0 if along_s else 0.5 * math.pi) + math.pi * self.rng.integers(2)
        colour = self.mat.cars[self.rng.choice(len(self.mat.cars), p=self.mat.car_p)]
        self.cars.append(
            [x, y, angle, self.rng.uniform(4.1, 4.9), self.rng.uniform(1.7, 1.9), colour]
        )

    def edge_cars(self, blk: Block, density: float, parked: bool) -> None:
        """Cars on the roads around a block (each block fills the lane on its side)."""
        d = self.lay.districts
        hw, sw = d.hw[blk.district], d.sw[blk.district]
        lateral = sw + (1.2 if parked else 0.5 * hw)
        for length, along_s, near, far in (
            (blk.ls, True, -lateral, blk.lt + lateral),
            (blk.lt, False, -lateral, blk.ls + lateral),
        ):
            for pos in (near, far):
                n = self.rng.poisson(max(length - 6.0, 0.0) * density)
                for a in self.rng.uniform(3.0, max(length - 3.0, 3.0), n):
                    if along_s:
                        self.car(blk, float(a), pos, True)
                    else:
                        self.car(blk, pos, float(a), False)

    # -- city-wide scatter --------------------------------------------------------------------
    def scattered_trees(self) -> None:
        """Park woods and tree clusters elsewhere, driven by the layout's clutter noise."""
        lay, fr, rng = self.lay, self.lay.frame, self.rng
        area = (fr.width_m + 20) * (fr.height_m + 20)
        n = rng.poisson(area * 0.012)
        x = rng.uniform(-10, fr.width_m + 10, n)
        y = rng.uniform(-10, fr.height_m + 10, n)
        r = rng.uniform(2.5, 5.5, n)
        h = rng.uniform(8.0, 22.0, n)
        draw = rng.random(n)
        colours = rng.integers(len(self.mat.trees), size=n)
        use = lay.districts.use[fr.sample_nearest(lay.label, x, y)]
        clutter = fr.sample(lay.clutter, x, y)
        dens = np.where(use == Use.PARK, np.clip(clutter + 0.8, 0.0, 1.0), 0.0)
        dens = np.where(use != Use.PARK, 0.3 * np.clip(clutter - 0.9, 0.0, 1.0), dens)
        keep = (
            (draw < dens)
            & (fr.sample(lay.path, x, y) > r * 0.7)
            & (fr.sample(lay.clear, x, y) > 0.0)
        )
        for i in np.flatnonzero(keep):
            self.trees.append([x[i], y[i], r[i], h[i], self.mat.trees[colours[i]]])

    def corridor_cars(self, field: F32, hw: F32, density: float) -> None:
        """Cars in 3.5 m lanes of a road given its signed centre-line distance field and
        half-width field (both coarse); headings follow the field's level lines."""
        fr, rng = self.lay.frame, self.rng
        n = rng.poisson(fr.width_m * fr.height_m * density)
        x, y = rng.uniform(0, fr.width_m, n), rng.uniform(0, fr.height_m, n)
        flip = rng.integers(2, size=n)
        colours = rng.choice(len(self.mat.cars), size=n, p=self.mat.car_p)
        length, width = rng.uniform(4.1, 4.9, n), rng.uniform(1.7, 1.9, n)
        d = fr.sample(field, x, y)
        gx = (fr.sample(field, x + 1, y) - fr.sample(field, x - 1, y)) / 2
        gy = (fr.sample(field, x, y + 1) - fr.sample(field, x, y - 1)) / 2
        g2 = np.maximum(gx * gx + gy * gy, 1e-6)
        target = np.sign(d) * (np.floor(np.abs(d) / 3.5) + 0.5) * 3.5
        half = np.asarray(fr.sample_nearest(hw, x, y), np.float64)
        keep = (np.abs(target) < half - 1.2) & (g2 > 0.5) & (g2 < 2.0)
        x, y = x - (d - target) * gx / g2, y - (d - target) * gy / g2
        angle = np.arctan2(gy, gx) + 0.5 * math.pi + math.pi * flip
        for i in np.flatnonzero(keep):
            self.cars.append([x[i], y[i], angle[i], length[i], width[i], self.mat.cars[colours[i]]])


def box_corners(boxes: F64) -> F64:
    """(n, 4, 2) corner coordinates of box rows."""
    cx, cy, ln, wd, ang = (boxes[:, i] for i in range(5))
    c, s = np.cos(ang), np.sin(ang)
    sl = np.array([-0.5, 0.5, 0.5, -0.5])[None, :] * ln[:, None]
    st = np.array([-0.5, -0.5, 0.5, 0.5])[None, :] * wd[:, None]
    x = cx[:, None] + sl * c[:, None] - st * s[:, None]
    y = cy[:, None] + sl * s[:, None] + st * c[:, None]
    return np.stack([x, y], axis=-1)
