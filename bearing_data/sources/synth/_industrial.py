"""Industrial blocks: corrugated sheds on paved lots, with parking, tanks or container yards."""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from ._builder import Block, Builder, Roof
from ._layout import Use

__all__ = ["Industrial"]


class Industrial(Builder):
    """Industrial block layouts."""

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
