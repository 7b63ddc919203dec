"""The ground a split owns: its blocks, where routes of a held-out benchmark may go.

A navigation step uses the block whose centre is nearest the UAV's position, so a route lies
on a split's ground when every point of it, and of a ``margin`` box around it (a flight cuts
corners by up to the waypoint radius), has its nearest block among the split's blocks. For a
city hold-out that is the test city; for a region split, the test cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bearing_data.errors import DatasetError
from bearing_data.geometry import GridSpec

from .dataset import EvalDataset

__all__ = ["DEFAULT_GROUND_MARGIN_M", "Ground", "split_ground"]

#: Margin kept on the split's ground around a route: the paper's waypoint radius (20 m).
DEFAULT_GROUND_MARGIN_M = 20.0
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Ground:
    """The blocks of one city a route may use (``allowed[block_y, block_x]``) and the margin
    (pixels) a route keeps inside them."""

    grid: GridSpec
    allowed: BoolArray
    margin_px: float = 0.0

    def _index(self, coord: NDArray[np.float64], n: int) -> NDArray[np.int64]:
        t, s = self.grid.tile_size, self.grid.stride_tiles
        return np.clip(np.rint((coord / t - 1) / s), 0, n - 1).astype(np.int64)

    def contains(self, x: ArrayLike, y: ArrayLike) -> BoolArray:
        """Whether each point, and its margin box, has its nearest blocks on the ground."""
        xs, ys = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
        m = self.margin_px
        step = self.grid.tile_size * self.grid.stride_tiles
        k = 1 if m <= 0 else max(2, math.ceil(2 * m / step) + 2)
        offsets = np.linspace(-m, m, k) if k > 1 else np.zeros(1)
        ok = np.ones(xs.shape, dtype=bool)
        for dx in offsets:
            bx = self._index(xs + dx, self.grid.n_blocks_x)
            for dy in offsets:
                ok &= self.allowed[self._index(ys + dy, self.grid.n_blocks_y), bx]
        return ok

    def segment(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """Whether the segment a -> b lies on the ground (checked every 1/8 tile)."""
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / (self.grid.tile_size / 8)) + 1)
        t = np.linspace(0.0, 1.0, n)
        return bool(self.contains(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])).all())

    def random_point(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """A uniform point of a uniformly drawn allowed block's sampling area."""
        by, bx = np.nonzero(self.allowed)
        i = int(rng.integers(len(bx)))
        t, s = self.grid.tile_size, self.grid.stride_tiles
        half = self.grid.half
        cx, cy = t * (bx[i] * s + 1.0), t * (by[i] * s + 1.0)
        return np.array([cx + rng.uniform(-half, half), cy + rng.uniform(-half, half)])


def split_ground(
    ds: EvalDataset, split: str, city_id: str, margin_m: float = DEFAULT_GROUND_MARGIN_M
) -> Ground:
    """The blocks of ``city_id`` that hold samples of ``split``, with a margin in metres."""
    info = ds.city(city_id)
    rows = ds.split(split)
    rows = rows[rows["city_id"].astype(str) == city_id]
    if not len(rows):
        raise DatasetError(
            f"city '{city_id}' has no samples of split '{split}', so no ground for routes",
            "choose a city of the split (or drop --city)",
        )
    allowed = np.zeros((info.grid.n_blocks_y, info.grid.n_blocks_x), dtype=bool)
    allowed[rows["block_y"].astype(int).to_numpy(), rows["block_x"].astype(int).to_numpy()] = True
    return Ground(info.grid, allowed, margin_m / info.gsd_m)
