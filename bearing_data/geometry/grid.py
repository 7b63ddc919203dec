"""Tiles, blocks and windows on the pixel grid of a city image (conventions section 2).

A tile of size T at (row r, col c) covers ``[T*c, T*c+T) x [T*r, T*r+T)``; a block (2 x 2
tiles, stride one tile by default) is indexed ``(block_x, block_y)`` along x and y, its centre
the corner its four tiles p1..p4 share.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "P_SLOT_OFFSETS",
    "BlockIndex",
    "GridSpec",
    "TileIndex",
    "Window",
]

FloatArray = NDArray[np.float64]

#: Relative centres of a block's tiles p1..p4 w.r.t. the block centre, in units of T/2, image
#: frame (x right, y down), row-major: top-left, top-right, bottom-left, bottom-right.
P_SLOT_OFFSETS: tuple[tuple[int, int], ...] = ((-1, -1), (1, -1), (-1, 1), (1, 1))


@dataclass(frozen=True, order=True)
class Window:
    """An axis-aligned pixel rectangle: column/row offset of its top-left corner and its size."""

    col_off: float
    row_off: float
    width: float
    height: float

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) in continuous pixel coordinates."""
        return (self.col_off, self.row_off, self.col_off + self.width, self.row_off + self.height)

    @property
    def center(self) -> tuple[float, float]:
        """(x, y) of the window's centre."""
        return (self.col_off + self.width / 2, self.row_off + self.height / 2)

    @property
    def area(self) -> float:
        """Area in square pixels."""
        return self.width * self.height

    def corners(self) -> FloatArray:
        """Corners as a (4, 2) array of (x, y): top-left, top-right, bottom-right, bottom-left."""
        x0, y0, x1, y1 = self.bounds
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)

    def slices(self) -> tuple[slice, slice]:
        """(row slice, column slice) for indexing an array; offsets must be whole pixels."""
        c0, r0 = int(self.col_off), int(self.row_off)
        if (c0, r0, int(self.width), int(self.height)) != (
            self.col_off,
            self.row_off,
            self.width,
            self.height,
        ):
            raise ValueError(f"{self} is not on whole pixels")
        return slice(r0, r0 + int(self.height)), slice(c0, c0 + int(self.width))

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies inside the half-open window."""
        x0, y0, x1, y1 = self.bounds
        return x0 <= x < x1 and y0 <= y < y1

    def intersection(self, other: Window) -> Window | None:
        """The overlapping window, or None when the two do not overlap."""
        x0 = max(self.col_off, other.col_off)
        y0 = max(self.row_off, other.row_off)
        x1 = min(self.col_off + self.width, other.col_off + other.width)
        y1 = min(self.row_off + self.height, other.row_off + other.height)
        if x1 <= x0 or y1 <= y0:
            return None
        return Window(x0, y0, x1 - x0, y1 - y0)


@dataclass(frozen=True, order=True)
class TileIndex:
    """A remote-sensing tile (RST) by row and column in the tile grid."""

    row: int
    col: int

    def name(self, city_id: str) -> str:
        """Stable tile id, e.g. ``34bc_r03_c12``."""
        return f"{city_id}_r{self.row:02d}_c{self.col:02d}"


@dataclass(frozen=True, order=True)
class BlockIndex:
    """A remote-sensing block (RSB): ``block_x`` counts along image x, ``block_y`` along y."""

    block_x: int
    block_y: int

    def name(self, city_id: str) -> str:
        """Stable block id, e.g. ``34bc_b03_07`` (block_x=3, block_y=7)."""
        return f"{city_id}_b{self.block_x:02d}_{self.block_y:02d}"


@dataclass(frozen=True)
class GridSpec:
    """Tile and block layout of one city image.

    A block is 2x2 adjacent tiles (the Bearing-UAV model consumes exactly four tiles); blocks
    start every ``stride_tiles`` tiles. Poses of a block are drawn in its sampling area, the
    square of half-size ``sampling_half`` pixels around the block centre.
    """

    width: int
    height: int
    tile_size: int = 256
    stride_tiles: int = 1
    sampling_half: float | None = None

    def __post_init__(self) -> None:
        if self.tile_size <= 0 or self.stride_tiles <= 0:
            raise ValueError("tile_size and stride_tiles must be positive")
        if self.width % self.tile_size or self.height % self.tile_size:
            raise ValueError(
                f"image {self.width}x{self.height} is not a multiple of the tile size "
                f"{self.tile_size}"
            )
        if self.n_tile_rows < 2 or self.n_tile_cols < 2:
            raise ValueError("the image must hold at least one 2x2 block of tiles")

    @property
    def half(self) -> float:
        """Half-size of the sampling area in pixels (default T/2)."""
        return self.tile_size / 2 if self.sampling_half is None else self.sampling_half

    @property
    def norm_unit(self) -> float:
        """Pixels per unit of the normalised offset: T/2, so the sampling area maps to [-1, 1]."""
        return self.tile_size / 2

    @property
    def n_tile_rows(self) -> int:
        return self.height // self.tile_size

    @property
    def n_tile_cols(self) -> int:
        return self.width // self.tile_size

    @property
    def n_blocks_x(self) -> int:
        return (self.n_tile_cols - 2) // self.stride_tiles + 1

    @property
    def n_blocks_y(self) -> int:
        return (self.n_tile_rows - 2) // self.stride_tiles + 1

    def tiles(self) -> list[TileIndex]:
        """Every tile, row-major."""
        return [TileIndex(r, c) for r in range(self.n_tile_rows) for c in range(self.n_tile_cols)]

    def blocks(self) -> list[BlockIndex]:
        """Every block, ordered by block_y then block_x (row-major over the image)."""
        return [
            BlockIndex(bx, by) for by in range(self.n_blocks_y) for bx in range(self.n_blocks_x)
        ]

    def tile_window(self, tile: TileIndex) -> Window:
        """Pixel window of a tile."""
        self._check_tile(tile)
        t = self.tile_size
        return Window(t * tile.col, t * tile.row, t, t)

    def block_window(self, block: BlockIndex) -> Window:
        """Pixel window of a block (2T x 2T)."""
        r0, c0 = self._block_origin(block)
        t = self.tile_size
        return Window(t * c0, t * r0, 2 * t, 2 * t)

    def block_center(self, block: BlockIndex) -> tuple[float, float]:
        """(cx, cy) pixel of the block centre: the corner shared by its four tiles."""
        r0, c0 = self._block_origin(block)
        t = self.tile_size
        return (float(t * (c0 + 1)), float(t * (r0 + 1)))

    def sampling_window(self, block: BlockIndex) -> Window:
        """Square around the block centre in which pose centres are drawn."""
        cx, cy = self.block_center(block)
        h = self.half
        return Window(cx - h, cy - h, 2 * h, 2 * h)

    def block_tiles(self, block: BlockIndex) -> tuple[TileIndex, TileIndex, TileIndex, TileIndex]:
        """The block's tiles in slot order p1..p4: top-left, top-right, bottom-left, bottom-right
        (row-major)."""
        r0, c0 = self._block_origin(block)
        return (
            TileIndex(r0, c0),
            TileIndex(r0, c0 + 1),
            TileIndex(r0 + 1, c0),
            TileIndex(r0 + 1, c0 + 1),
        )

    def nearest_block(self, x: float, y: float) -> BlockIndex:
        """The block whose centre is nearest to a pixel (clamped to the grid)."""
        t, s = self.tile_size, self.stride_tiles
        bx = round((x / t - 1) / s)
        by = round((y / t - 1) / s)
        return BlockIndex(
            int(min(max(bx, 0), self.n_blocks_x - 1)), int(min(max(by, 0), self.n_blocks_y - 1))
        )

    def _block_origin(self, block: BlockIndex) -> tuple[int, int]:
        if not (0 <= block.block_x < self.n_blocks_x and 0 <= block.block_y < self.n_blocks_y):
            raise IndexError(
                f"block ({block.block_x}, {block.block_y}) is outside the "
                f"{self.n_blocks_x}x{self.n_blocks_y} block grid"
            )
        return block.block_y * self.stride_tiles, block.block_x * self.stride_tiles

    def _check_tile(self, tile: TileIndex) -> None:
        if not (0 <= tile.row < self.n_tile_rows and 0 <= tile.col < self.n_tile_cols):
            raise IndexError(
                f"tile (row {tile.row}, col {tile.col}) is outside the "
                f"{self.n_tile_rows}x{self.n_tile_cols} tile grid"
            )
