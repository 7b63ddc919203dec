"""Downtown blocks: perimeter buildings round courtyards, towers, or parcels of mid-rises."""

from __future__ import annotations

from itertools import pairwise

from ._builder import Block, Builder, Roof
from ._layout import Use

__all__ = ["Downtown"]


class Downtown(Builder):
    """Downtown block layouts."""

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
