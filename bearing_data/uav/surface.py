"""A city's DSM prepared once for ray casting: its highest and lowest column per block.

Casting a view's rays needs the height range under the view and, for skipping empty space, the
highest column of every ``BLOCK`` x ``BLOCK`` cell block the rays cross. Both come from the
block grids of the whole DSM, computed once per city (1/64 of the DSM's size), instead of a copy
of the DSM under every view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["BLOCK", "Surface"]

F32 = NDArray[np.float32]

#: Side (cells) of the blocks whose highest column lets a ray skip them.
BLOCK = 8


def _block_reduce(dsm: F32, pad: float, fn: str) -> F32:
    """``fn`` ('max' or 'min') of every BLOCK x BLOCK block of ``dsm`` (edge blocks padded)."""
    h, w = dsm.shape
    nby, nbx = -(-h // BLOCK), -(-w // BLOCK)
    full = np.full((nby * BLOCK, nbx * BLOCK), pad, np.float32)
    full[:h, :w] = dsm
    blocks = full.reshape(nby, BLOCK, nbx, BLOCK)
    out = blocks.max(axis=(1, 3)) if fn == "max" else blocks.min(axis=(1, 3))
    return np.ascontiguousarray(out, dtype=np.float32)


@dataclass(frozen=True, eq=False)
class Surface:
    """A DSM prepared for the ray cast, once per city.

    ``heights``: the DSM (metres, on the city grid) in a buffer whose rows are padded to a
    length that is not a power of two (a ray walking down a column of a 2048 or 4096 px DSM
    would otherwise find every row in the same cache set) and whose size is a whole number of
    blocks; ``rows, cols``: the DSM's own size (cells beyond it are not the DSM's); ``bmax``,
    ``bmin``: the highest and lowest column of each block (``bmax[by, bx]`` covers rows
    ``by * BLOCK`` to ``by * BLOCK + BLOCK - 1``); ``top``: the highest value. Build it with
    :meth:`of`; it holds a copy of the DSM.
    """

    heights: F32
    rows: int
    cols: int
    bmax: F32
    bmin: F32
    top: float

    @classmethod
    def of(cls, dsm: F32) -> Surface:
        """The surface of a DSM."""
        rows, cols = dsm.shape
        lo, hi = float(dsm.min()), float(dsm.max())
        nby, nbx = -(-rows // BLOCK), -(-cols // BLOCK)
        heights = np.full((nby * BLOCK, nbx * BLOCK + 2 * BLOCK), lo, np.float32)
        heights[:rows, :cols] = dsm
        return cls(heights, rows, cols, _block_reduce(dsm, lo, "max"),
                   _block_reduce(dsm, hi, "min"), hi)  # fmt: skip

    @property
    def dsm(self) -> F32:
        """The DSM itself (a view into ``heights``)."""
        return self.heights[: self.rows, : self.cols]

    def height_range(self, x0: int, y0: int, x1: int, y1: int) -> tuple[float, float]:
        """Lowest and highest column of the blocks covering DSM pixels [x0, x1) x [y0, y1)
        (a box inside the DSM): bounds of the exact range, a block's width wider at most."""
        bx0, by0 = x0 // BLOCK, y0 // BLOCK
        bx1, by1 = math.ceil(x1 / BLOCK), math.ceil(y1 / BLOCK)
        return (
            float(self.bmin[by0:by1, bx0:bx1].min()),
            float(self.bmax[by0:by1, bx0:bx1].max()),
        )
