"""Object placement: every district's street blocks populated by its land use.

Objects are laid out block by block in each district's street-grid frame. All random draws
depend only on metre geometry, never on pixels, so the layout is identical across gsd.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ._builder import BOX_COLS, Block, Builder, Roof, box_corners
from ._fields import F64
from ._layout import Layout, Use
from ._palette import CROPS, Materials, Palette


@dataclass(frozen=True)
class Scene:
    """All placed objects (metres, image frame), each array in drawing order."""

    boxes: F64  # (n, 10), see BOX_COLS
    parcels: list[F64]  # ground polygons (k, 2)
    parcel_attr: F64  # (m, 5): colour, stripe angle, period, amp, line width (0 = rows)
    trees: F64  # (t, 5): x, y, radius, height, colour, sorted by height
    cars: F64  # (c, 6): x, y, angle, length, width, colour
    palette: Palette
    materials: Materials


class _CityBuilder(Builder):
    """Land-use specific block layouts."""

    def residential(self, blk: Block) -> None:
        """Detached houses on lots along both long edges, or apartment slabs."""
        if self.rng.random() < 0.2 and blk.lt > 40:
            self.apartments(blk)
            return
        self.edge_cars(blk, 0.035, parked=True)
        rows = 2 if blk.lt >= 26 else 1
        depth = blk.lt / rows
        for row in range(rows):
            s = self.rng.uniform(0.0, 4.0)
            while s < blk.ls - 8:
                w = min(self.rng.uniform(11.0, 20.0), blk.ls - s)
                if w < 8:
                    break
                self.house(blk, s, w, row, depth)
                s += w
        if self.rng.random() < 0.6:
            spacing, r = self.rng.uniform(8.0, 13.0), self.rng.uniform(2.0, 3.5)
            self.tree_row(blk, 1.2, spacing, r, 9.0)
            self.tree_row(blk, blk.lt - 1.2, spacing, r, 9.0)

    def house(self, blk: Block, s: float, w: float, row: int, depth: float) -> None:
        """One house (optional wing, shed and garden trees) on the lot [s, s + w]."""
        rng = self.rng
        hl = max(7.0, rng.uniform(0.55, 0.85) * w)
        hd = min(rng.uniform(8.0, 13.0), depth - 4.0)
        if hd < 6.0:
            return
        setback = rng.uniform(2.5, 6.0) if depth - hd > 9 else 1.5

        def t_of(local: float) -> float:
            return local if row == 0 else blk.lt - local

        sc = s + w / 2 + rng.uniform(-0.5, 0.5) * (w - hl)
        h = rng.uniform(5.5, 9.5)
        roof = Roof(rng.choice([Roof.HIP, Roof.GABLE, Roof.FLAT], p=[0.5, 0.4, 0.1]))
        colour = self.roof_colour(Use.RESIDENTIAL)
        bid = self.building(blk.district)
        self.box(blk, sc, t_of(setback + hd / 2), hl, hd, h, colour, roof, bid)
        if setback > 2.0 and rng.random() < 0.6:  # driveway from the street to the house
            ds = sc + rng.choice([-1.0, 1.0]) * rng.uniform(0.0, max(hl / 2 - 1.5, 0.0))
            t0, t1 = sorted((t_of(-0.5), t_of(setback + 0.5)))
            self.parcel(blk, ds - 1.4, ds + 1.4, t0, t1, self.pick(self.paved))
        if rng.random() < 0.2:
            ww, ext = rng.uniform(4.0, 6.5), rng.uniform(4.0, 8.0)
            if setback + hd + ext < depth - 1.5:
                ws = sc + rng.choice([-1.0, 1.0]) * (hl - ww) / 2
                self.box(
                    blk,
                    ws,
                    t_of(setback + hd + ext / 2 - 1.0),
                    ww,
                    ext + 2.0,
                    h * 0.9,
                    colour,
                    roof,
                    bid,
                )
        back0, back1 = setback + hd + 2.0, depth - 1.5
        if back1 - back0 > 4 and rng.random() < 0.3:
            a, b = rng.uniform(3.0, 5.0, 2)
            shed = self.building(blk.district)
            self.box(
                blk,
                s + rng.uniform(a / 2, w - a / 2),
                t_of(back1 - b / 2),
                a,
                b,
                2.5,
                self.roof_colour(Use.DOWNTOWN),
                Roof.FLAT,
                shed,
            )
        if back1 - back0 > 2:
            for _ in range(rng.poisson(1.3)):
                x, y = blk.xy(s + rng.uniform(1.5, w - 1.5), t_of(rng.uniform(back0, back1)))
                self.tree(x, y, rng.uniform(2.0, 4.5), rng.uniform(5.0, 14.0))

    def apartments(self, blk: Block) -> None:
        """Parallel flat-roofed slabs with a parking strip and scattered trees."""
        rng = self.rng
        self.edge_cars(blk, 0.05, parked=True)
        d = rng.uniform(11.0, 15.0)
        h = rng.uniform(12.0, 30.0)
        off = rng.uniform(5.0, 9.0)
        for t in (off + d / 2, blk.lt - off - d / 2):
            s = rng.uniform(2.0, 6.0)
            while s < blk.ls - 25:
                length = min(rng.uniform(30.0, 70.0), blk.ls - s - 2)
                bid = self.building(blk.district)
                hh = h * rng.uniform(0.85, 1.15)
                self.box(
                    blk,
                    s + length / 2,
                    t,
                    length,
                    d,
                    hh,
                    self.roof_colour(Use.DOWNTOWN),
                    Roof.FLAT,
                    bid,
                )
                self.rooftop(blk, s + length / 2, t, length, d, hh, bid)
                s += length + rng.uniform(8.0, 15.0)
        mid = blk.lt / 2
        if blk.lt - 2 * (off + d) > 14:
            self.parking(blk, 3.0, blk.ls - 3.0, mid - 5.5, mid + 5.5)
        for _ in range(rng.poisson(blk.ls * blk.lt / 500)):
            x, y = blk.xy(rng.uniform(0, blk.ls), rng.uniform(0, blk.lt))
            self.tree(x, y, rng.uniform(2.5, 5.0), rng.uniform(6.0, 16.0))

    def parking(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> None:
        """Asphalt lot with stall lines and two rows of parked cars."""
        self.parcel(blk, s0, s1, t0, t1, self.mat.arterial, (0.0, 2.6, 1.4, 0.15))
        for t in (t0 + 2.5, t1 - 2.5):
            for s in np.arange(s0 + 1.3, s1 - 1.3, 2.6):
                if self.rng.random() < 0.55:
                    self.car(blk, float(s), t + self.rng.uniform(-0.2, 0.2), False)

    def downtown(self, blk: Block) -> None:
        """Perimeter blocks with courtyards, towers, or subdivided parcels of mid-rises."""
        rng = self.rng
        self.edge_cars(blk, 0.07, parked=False)
        kind = rng.choice(3, p=[0.45, 0.2, 0.35])
        depth = rng.uniform(12.0, 18.0)
        if kind == 0 and min(blk.ls, blk.lt) > 2 * depth + 8:
            base = rng.uniform(15.0, 40.0)
            for t in (depth / 2, blk.lt - depth / 2):
                self.segments(blk, 0.0, blk.ls, t, depth, base, along_s=True)
            for s in (depth / 2, blk.ls - depth / 2):
                self.segments(blk, depth, blk.lt - depth, s, depth, base, along_s=False)
            for _ in range(rng.integers(0, 5)):
                x, y = blk.xy(
                    rng.uniform(depth + 3, blk.ls - depth - 3),
                    rng.uniform(depth + 3, blk.lt - depth - 3),
                )
                self.tree(x, y, rng.uniform(2.5, 5.0), rng.uniform(6.0, 12.0))
        else:
            cuts = (
                [0.0, blk.ls]
                if kind == 1
                else sorted([0.0, blk.ls, *rng.uniform(0.25, 0.75, rng.integers(1, 3)) * blk.ls])
            )
            tall = (25.0, 80.0) if kind == 1 else (12.0, 45.0)
            for s0, s1 in pairwise(cuts):
                m = rng.uniform(0.5, 4.0)
                self.mid_rise(blk, s0 + m, s1 - m, m, blk.lt - m, rng.uniform(*tall))
        if rng.random() < 0.5 and self.lay.districts.sw[blk.district] >= 3.0:
            sw = self.lay.districts.sw[blk.district]
            spacing = rng.uniform(9.0, 14.0)
            self.tree_row(blk, -sw / 2, spacing, 2.5, 10.0)
            self.tree_row(blk, blk.lt + sw / 2, spacing, 2.5, 10.0)

    def segments(
        self, blk: Block, a0: float, a1: float, c: float, depth: float, base: float, along_s: bool
    ) -> None:
        """A row of abutting buildings of varying height along one block edge."""
        a = a0
        while a1 - a > 6:
            length = min(self.rng.uniform(15.0, 35.0), a1 - a)
            if a1 - a - length < 8:
                length = a1 - a
            mid = a + length / 2
            h = base * self.rng.uniform(0.75, 1.25)
            bid = self.building(blk.district)
            colour = self.roof_colour(Use.DOWNTOWN)
            s, t, ls, lt = (mid, c, length, depth) if along_s else (c, mid, depth, length)
            self.box(blk, s, t, ls, lt, h, colour, Roof.FLAT, bid)
            self.rooftop(blk, s, t, ls, lt, h, bid)
            a += length

    def mid_rise(self, blk: Block, s0: float, s1: float, t0: float, t1: float, h: float) -> None:
        """One flat-roofed building filling a parcel, sometimes L-shaped with a lower wing."""
        fitted = self.fit(blk, s0, s1, t0, t1)
        if fitted is None:
            return
        s0, s1, t0, t1 = fitted
        ls, lt = s1 - s0, t1 - t0
        if ls < 8 or lt < 8:
            return
        bid = self.building(blk.district)
        colour = self.roof_colour(Use.DOWNTOWN)
        if self.rng.random() < 0.35 and ls > 20 and lt > 20:
            f = self.rng.uniform(0.4, 0.6)
            self.box(blk, s0 + ls / 2, t0 + f * lt / 2, ls, f * lt, h, colour, Roof.FLAT, bid)
            wing = self.rng.uniform(0.3, 0.5) * ls
            wing_t = (1 - f) * lt
            hw = h * self.rng.uniform(0.5, 0.9)
            self.box(blk, s0 + wing / 2, t1 - wing_t / 2, wing, wing_t, hw, colour, Roof.FLAT, bid)
            self.rooftop(blk, s0 + ls / 2, t0 + f * lt / 2, ls, f * lt, h, bid)
        else:
            self.box(blk, s0 + ls / 2, t0 + lt / 2, ls, lt, h, colour, Roof.FLAT, bid)
            self.rooftop(blk, s0 + ls / 2, t0 + lt / 2, ls, lt, h, bid)

    def industrial(self, blk: Block) -> None:
        """Large sheds with corrugated roofs on paved lots, parking rows and tanks."""
        rng = self.rng
        self.edge_cars(blk, 0.015, parked=True)
        cuts = sorted([0.0, blk.ls, *rng.uniform(0.15, 0.85, rng.integers(1, 4)) * blk.ls])
        for s0, s1 in pairwise(cuts):
            if s1 - s0 < 30:
                continue
            self.parcel(blk, s0 + 2, s1 - 2, 2.0, blk.lt - 2, self.pick(self.paved))
            ls = rng.uniform(0.5, 0.85) * (s1 - s0 - 8)
            lt = rng.uniform(0.45, 0.75) * (blk.lt - 8)
            sc = s0 + 4 + ls / 2 + rng.uniform(0, s1 - s0 - 8 - ls)
            tc = blk.lt - 4 - lt / 2 if rng.random() < 0.5 else 4 + lt / 2
            h = rng.uniform(7.0, 16.0)
            fitted = self.fit(blk, sc - ls / 2, sc + ls / 2, tc - lt / 2, tc + lt / 2)
            if fitted is None:
                continue
            sc, tc = 0.5 * (fitted[0] + fitted[1]), 0.5 * (fitted[2] + fitted[3])
            ls, lt = fitted[1] - fitted[0], fitted[3] - fitted[2]
            bid = self.building(blk.district)
            colour = self.roof_colour(Use.INDUSTRIAL)
            period = rng.uniform(0.8, 1.6) if rng.random() < 0.7 else 0.0
            self.box(blk, sc, tc, ls, lt, h, colour, Roof.FLAT, bid, period)
            self.rooftop(blk, sc, tc, ls, lt, h, bid)
            free0, free1 = (
                (2.0, tc - lt / 2 - 2) if tc > blk.lt / 2 else (tc + lt / 2 + 2, blk.lt - 2)
            )
            self.yard_fill(blk, s0 + 4, s1 - 4, free0, free1)

    def yard_fill(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> None:
        """The open part of an industrial lot: parking, tanks, an office or a container yard."""
        rng = self.rng
        if t1 - t0 > 12:
            if rng.random() < 0.15:
                self.tanks(blk, s0, s1, t0, t1)
                return
            self.parking(blk, s0, s1, t0 + 1, t0 + 12)
            t0 += 13
        if t1 - t0 < 14 or s1 - s0 < 20:
            return
        if rng.random() < 0.5:
            ls, lt = rng.uniform(15.0, min(40.0, s1 - s0)), rng.uniform(10.0, min(20.0, t1 - t0))
            sc = s0 + ls / 2 + rng.uniform(0.0, s1 - s0 - ls)
            fitted = self.fit(blk, sc - ls / 2, sc + ls / 2, t0 + 1, t0 + 1 + lt)
            if fitted is not None:
                bid = self.building(blk.district)
                a0, a1, b0, b1 = fitted
                self.box(
                    blk,
                    (a0 + a1) / 2,
                    (b0 + b1) / 2,
                    a1 - a0,
                    b1 - b0,
                    rng.uniform(5.0, 10.0),
                    self.roof_colour(Use.INDUSTRIAL),
                    Roof.FLAT,
                    bid,
                )
        else:
            self.containers(blk, s0, s1, t0 + 1, t1 - 1)

    def containers(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> None:
        """A yard of shipping containers in rows, one to three high, with aisles."""
        rng = self.rng
        length = 12.2 if rng.random() < 0.7 else 6.1
        for k, t in enumerate(np.arange(t0 + 1.3, t1 - 1.3, 2.75)):
            if k % 4 == 3:
                continue  # aisle
            for s in np.arange(s0 + length / 2, s1 - length / 2, length + 0.4):
                if rng.random() < 0.8:
                    bid = self.building(blk.district)
                    self.box(
                        blk,
                        float(s),
                        float(t),
                        length,
                        2.44,
                        2.6 * rng.integers(1, 4),
                        self.pick(self.container),
                        Roof.FLAT,
                        bid,
                    )

    def tanks(self, blk: Block, s0: float, s1: float, t0: float, t1: float) -> None:
        """A row of round storage tanks."""
        r = min(self.rng.uniform(5.0, 12.0), (t1 - t0) / 2 - 1)
        if r < 3:
            return
        colour = self.pick(self.tank)
        for s in np.arange(s0 + r + 1, s1 - r, 2 * r + 3):
            bid = self.building(blk.district)
            self.box(
                blk,
                float(s),
                (t0 + t1) / 2,
                2 * r,
                2 * r,
                self.rng.uniform(8.0, 15.0),
                colour,
                Roof.TANK,
                bid,
            )

    def farmland(self, blk: Block) -> None:
        """Strip fields with row texture, hedgerows and an occasional farmstead."""
        rng = self.rng
        rotate = rng.random() < 0.3
        span = blk.lt if not rotate else blk.ls
        a = 0.0
        while span - a > 8:
            width = min(rng.uniform(12.0, 45.0), span - a)
            crop = rng.integers(len(CROPS))
            _, period, amp, line = CROPS[crop]
            colour = self.pick(self.crops[crop])
            rel = 0.5 * math.pi if not rotate else 0.0
            stripe = (rel + rng.normal(0, 0.03), period * rng.uniform(0.8, 1.25), amp, line)
            m = rng.uniform(0.5, 1.5)
            length = blk.lt if rotate else blk.ls
            cuts = np.cumsum(rng.uniform(60.0, 160.0, 1 + int(length / 60.0)))
            ends = [0.0, *cuts[cuts < length - 30.0], length]
            for e0, e1 in pairwise(ends):
                e0, e1 = (e0 + m, e1 - m) if e0 > 0 else (e0, e1 - m)
                if rotate:
                    self.parcel(blk, a + m, a + width - m, e0, e1, colour, stripe)
                else:
                    self.parcel(blk, e0, e1, a + m, a + width - m, colour, stripe)
            if not rotate and rng.random() < 0.25:
                self.tree_row(blk, a + width, rng.uniform(3.0, 6.0), rng.uniform(2.5, 4.0), 11.0)
            a += width
        if rng.random() < 0.35:
            s0 = rng.uniform(5.0, max(blk.ls - 60.0, 5.0))
            self.parcel(blk, s0, s0 + 50, 2.0, 40.0, self.pick(self.yard))
            bid = self.building(blk.district)
            self.box(
                blk,
                s0 + 10,
                10.0,
                12.0,
                10.0,
                7.0,
                self.roof_colour(Use.RESIDENTIAL),
                Roof.HIP,
                bid,
            )
            barn = self.building(blk.district)
            self.box(
                blk,
                s0 + 33,
                22.0,
                rng.uniform(18, 30),
                rng.uniform(10, 18),
                8.0,
                self.roof_colour(Use.INDUSTRIAL),
                Roof.GABLE,
                barn,
            )
            for _ in range(rng.integers(3, 9)):
                x, y = blk.xy(s0 + rng.uniform(-3, 53), rng.uniform(30, 42))
                self.tree(x, y, rng.uniform(3.0, 5.0), rng.uniform(8.0, 16.0))


def _extents(layout: Layout) -> F64:
    """Per-district bounding box (x0, x1, y0, y1) in metres of its coarse cells."""
    fr = layout.frame
    xs, ys = fr.coarse_xy()
    rows, cols = layout.label.shape
    flat = layout.label.ravel().astype(np.intp)
    x = np.tile(xs, rows).astype(np.float64)
    y = np.repeat(ys, cols).astype(np.float64)
    n = len(layout.districts.use)
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    for k, coord in enumerate((x, y)):
        np.minimum.at(lo[:, k], flat, coord)
        np.maximum.at(hi[:, k], flat, coord)
    half = 0.5 * fr.cell
    return np.stack([lo[:, 0] - half, hi[:, 0] + half, lo[:, 1] - half, hi[:, 1] + half], 1)


def _blocks(layout: Layout, district: int, extent: F64) -> Iterator[Block]:
    """Street blocks of one district that have a part in it (district bbox ``extent``)."""
    d, fr = layout.districts, layout.frame
    c, s = math.cos(d.angle[district]), math.sin(d.angle[district])
    su, sv, ou, ov = d.su[district], d.sv[district], d.ou[district], d.ov[district]
    inset = d.hw[district] + d.sw[district]
    margin = 0.5 * math.hypot(su, sv)
    x0, x1, y0, y1 = extent
    xs = np.array([max(x0, 0.0) - margin, min(x1, fr.width_m) + margin])
    ys = np.array([max(y0, 0.0) - margin, min(y1, fr.height_m) + margin])
    cx, cy = np.meshgrid(xs, ys)
    us, vs = cx * c + cy * s, -cx * s + cy * c
    for i in range(math.floor((us.min() - ou) / su), math.ceil((us.max() - ou) / su)):
        for j in range(math.floor((vs.min() - ov) / sv), math.ceil((vs.max() - ov) / sv)):
            uc, vc = ou + (i + 0.5) * su, ov + (j + 0.5) * sv
            x, y = uc * c - vc * s, uc * s + vc * c
            reach = 0.5 * math.hypot(su, sv)
            if not (-reach < x < fr.width_m + reach and -reach < y < fr.height_m + reach):
                continue
            # Keep blocks that have any part in the district (objects are checked later).
            pu = uc + np.array([0.0, -0.35, 0.35, -0.35, 0.35]) * su
            pv = vc + np.array([0.0, -0.35, -0.35, 0.35, 0.35]) * sv
            labels = fr.sample_nearest(layout.label, pu * c - pv * s, pu * s + pv * c)
            if not np.any(labels == district):
                continue
            lu, lv = su - 2 * inset, sv - 2 * inset
            angle = d.angle[district] if lu >= lv else d.angle[district] + 0.5 * math.pi
            ls, lt = max(lu, lv), min(lu, lv)
            ca, sa = math.cos(angle), math.sin(angle)
            ox = x - 0.5 * ls * ca + 0.5 * lt * sa
            oy = y - 0.5 * ls * sa - 0.5 * lt * ca
            yield Block(district, ox, oy, angle, ls, lt)


def place_objects(rng: np.random.Generator, layout: Layout) -> Scene:
    """Populate every district, then drop buildings that hit arterials, water or neighbours."""
    b = _CityBuilder(layout, rng)
    handlers = {
        Use.DOWNTOWN: b.downtown,
        Use.RESIDENTIAL: b.residential,
        Use.INDUSTRIAL: b.industrial,
        Use.FARMLAND: b.farmland,
    }
    extents = _extents(layout)
    for district, use in enumerate(layout.districts.use):
        handler = handlers.get(Use(use))
        if handler is not None and np.isfinite(extents[district, 0]):
            for blk in _blocks(layout, district, extents[district]):
                handler(blk)
    b.scattered_trees()
    fr = layout.frame
    q, line = layout.warped, layout.bisector
    signed = q[..., 0] * line[..., 0] + q[..., 1] * line[..., 1] + line[..., 2]
    b.corridor_cars(signed, layout.districts.art_hw[layout.label].astype(np.float32), 0.002)
    if layout.highway_curve is not None:
        hw = np.full(fr.coarse_shape, layout.highway_hw, np.float32)
        b.corridor_cars(layout.highway, hw, 0.003)

    boxes = np.array(b.boxes, np.float64).reshape(-1, len(BOX_COLS))
    if len(boxes):
        corners = box_corners(boxes).reshape(-1, 2)
        owner = np.repeat(np.asarray(b.bdistrict)[boxes[:, 9].astype(np.intp)], 4)
        ok = (fr.sample_nearest(layout.label, corners[:, 0], corners[:, 1]) == owner) & (
            fr.sample(layout.clear, corners[:, 0], corners[:, 1]) > 0.5
        )
        bad = np.zeros(len(b.bdistrict), bool)
        np.logical_or.at(bad, np.repeat(boxes[:, 9].astype(np.intp), 4), ~ok)
        boxes = boxes[~bad[boxes[:, 9].astype(np.intp)]]

    # Ground parcels may not spill into another district.
    # Corners on arterials, highway or water are fine: those are drawn over the parcel.
    keep = [
        k
        for k, (p, d) in enumerate(zip(b.parcels, b.pdistrict, strict=True))
        if np.all(
            (fr.sample_nearest(layout.label, p[:, 0], p[:, 1]) == d)
            | (fr.sample(layout.clear, p[:, 0], p[:, 1]) < 0.0)
        )
    ]
    parcels = [b.parcels[k] for k in keep]
    trees = np.array(b.trees, np.float64).reshape(-1, 5)
    lobe_ang = rng.uniform(0, 2 * math.pi, (len(trees), 2))
    lobes = np.repeat(trees, 2, axis=0)
    lobes[:, 0] += 0.45 * lobes[:, 2] * np.cos(lobe_ang.ravel())
    lobes[:, 1] += 0.45 * lobes[:, 2] * np.sin(lobe_ang.ravel())
    lobes[:, 2] *= rng.uniform(0.55, 0.75, len(lobes))
    lobes[:, 3] *= 0.92
    trees = np.concatenate([trees, lobes])
    trees = trees[np.argsort(trees[:, 3], kind="stable")]
    return Scene(
        boxes=boxes,
        parcels=parcels,
        parcel_attr=np.array(b.pattr, np.float64).reshape(-1, 5)[keep],
        trees=trees,
        cars=np.array(b.cars, np.float64).reshape(-1, 6),
        palette=b.pal,
        materials=b.mat,
    )
