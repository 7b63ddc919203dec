"""Farmland blocks: strip fields with row texture, hedgerows and an occasional farmstead."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np

from ._builder import Block, Builder, Roof
from ._layout import Use
from ._palette import CROPS

__all__ = ["Farmland"]


class Farmland(Builder):
    """Farmland block layouts."""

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
