"""Residential blocks: detached houses on lots along both long edges, or apartment slabs."""

from __future__ import annotations

from ._builder import Block, Builder, Roof
from ._layout import Use

__all__ = ["Residential"]


class Residential(Builder):
    """Residential block layouts."""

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
