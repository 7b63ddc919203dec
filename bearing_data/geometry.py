"""Pixel geometry of tiles, blocks, poses and labels, as frozen values and pure functions.

Coordinates are continuous image coordinates: x to the right, y down, the top-left corner of the
top-left pixel at (0, 0), so pixel ``(col, row)`` covers ``[col, col+1) x [row, row+1)`` and its
centre is ``(col + 0.5, row + 0.5)``. A tile of size T at (row r, col c) covers
``[T*c, T*c+T) x [T*r, T*r+T)``; a block's centre is the corner its four tiles share.

Heading (``heading_deg``) is a compass bearing, clockwise from grid north (image up), in [0, 360).
The reference angle ``theta`` measures the same direction counter-clockwise:
``theta = (360 - heading) % 360``; the regression target is ``(cos theta, sin theta)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "OVERLAP_EPS",
    "P_SLOT_OFFSETS",
    "BlockIndex",
    "Footprints",
    "GridSpec",
    "TileIndex",
    "Window",
    "angle_difference",
    "footprint_iou",
    "footprint_ious",
    "heading_to_theta",
    "heading_to_vector",
    "intersection_area",
    "normalize_offset",
    "overlaps_any",
    "patch_affine",
    "patch_corners",
    "squares_overlap",
    "theta_to_heading",
    "to_uccs",
    "vector_to_heading",
    "wrap_degrees",
]

FloatArray = NDArray[np.float64]
_Num = TypeVar("_Num", float, FloatArray)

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


def normalize_offset(u: _Num, v: _Num, cx: float, cy: float, unit: float) -> tuple[_Num, _Num]:
    """Offset of (u, v) from the block centre in units of ``unit`` pixels, image frame (y down)."""
    return (u - cx) / unit, (v - cy) / unit


def to_uccs(x_norm: _Num, y_norm: _Num) -> tuple[_Num, _Num]:
    """The normalised offset in the Cartesian y-up frame used by the reference code."""
    return x_norm, -y_norm


def wrap_degrees(angle_deg: _Num) -> _Num:
    """An angle in [0, 360): ``%`` alone can return 360.0 for tiny negative inputs."""
    if isinstance(angle_deg, float | int):
        wrapped = float(angle_deg) % 360.0
        return 0.0 if wrapped >= 360.0 else wrapped
    arr = np.mod(angle_deg, 360.0)
    return np.where(arr >= 360.0, 0.0, arr)


def heading_to_theta(heading_deg: _Num) -> _Num:
    """Counter-clockwise reference angle (degrees) of a clockwise compass heading."""
    return wrap_degrees(360.0 - heading_deg)


theta_to_heading = heading_to_theta  # the map is its own inverse


def heading_to_vector(heading_deg: _Num) -> tuple[_Num, _Num]:
    """Regression target (cos theta, sin theta) of a heading."""
    if isinstance(heading_deg, float | int):
        theta = math.radians(heading_to_theta(float(heading_deg)))
        return math.cos(theta), math.sin(theta)
    rad = np.deg2rad(heading_to_theta(heading_deg))
    return np.cos(rad), np.sin(rad)


def vector_to_heading(cos_theta: ArrayLike, sin_theta: ArrayLike) -> FloatArray:
    """Compass heading in [0, 360) of a (cos theta, sin theta) vector of any length."""
    theta = np.rad2deg(np.arctan2(np.asarray(sin_theta, float), np.asarray(cos_theta, float)))
    return np.asarray(heading_to_theta(theta), dtype=np.float64)


def angle_difference(a_deg: ArrayLike, b_deg: ArrayLike) -> FloatArray:
    """Smallest absolute difference between two angles, in [0, 180] degrees."""
    d = np.abs(np.asarray(a_deg, float) - np.asarray(b_deg, float)) % 360.0
    return np.asarray(np.minimum(d, 360.0 - d), dtype=np.float64)


def _axes(heading_deg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Image-frame unit vectors (..., 2) of a patch's right (+x) and down (+y) axes at a
    heading (a number or an array)."""
    h = np.deg2rad(heading_deg)
    c, s = np.cos(h), np.sin(h)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def _centres(u: ArrayLike, v: ArrayLike) -> FloatArray:
    """Points (..., 2) from their coordinates."""
    return np.stack(np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float)), axis=-1)


#: A patch's corners in its own frame, in units of half its size: TL, TR, BR, BL.
_CORNER_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def patch_corners(
    u: ArrayLike, v: ArrayLike, size: ArrayLike, heading_deg: ArrayLike
) -> FloatArray:
    """Image-frame corners (4, 2) of a patch centred at (u, v) whose "up" points along the heading.

    Order follows the patch's own frame: top-left, top-right, bottom-right, bottom-left. Arrays
    of N poses give (N, 4, 2), each exactly what its pose alone gives.
    """
    right, down = _axes(heading_deg)
    local = _CORNER_SIGNS * (np.asarray(size, float) / 2)[..., None, None]
    corners = (
        _centres(u, v)[..., None, :]
        + local[..., :1] * right[..., None, :]
        + local[..., 1:] * down[..., None, :]
    )
    return np.asarray(corners, dtype=np.float64)


def patch_affine(u: ArrayLike, v: ArrayLike, size: ArrayLike, heading_deg: ArrayLike) -> FloatArray:
    """2x3 matrix mapping patch pixel indices to city pixel indices (OpenCV's inverse map).

    OpenCV puts pixel centres at integer indices, so continuous coordinate ``x`` is index
    ``x - 0.5`` on both sides; the patch's "up" points along ``heading_deg``. Arrays of N poses
    give (N, 2, 3), each exactly what its pose alone gives.
    """
    right, down = _axes(heading_deg)
    a0 = (0.5 - np.asarray(size, float) / 2)[..., None]  # index 0's centre from the patch centre
    origin = _centres(u, v) - 0.5 + a0 * right + a0 * down
    return np.ascontiguousarray(np.stack([right, down, origin], axis=-1), dtype=np.float64)


def intersection_area(corners: FloatArray, window: Window) -> float:
    """Area (px^2) of the intersection of a convex polygon with an axis-aligned window."""
    origin = np.array([window.col_off, window.row_off])  # small numbers keep float32 exact
    poly = np.ascontiguousarray(corners - origin, dtype=np.float32).reshape(-1, 1, 2)
    rect = (window.corners() - origin).astype(np.float32).reshape(-1, 1, 2)
    inter, _ = cv2.intersectConvexConvex(poly, rect)
    return max(float(inter), 0.0)


def footprint_ious(corners: FloatArray, windows: list[Window], area: float) -> FloatArray:
    """IoU of N convex footprints (N, V, 2) of known equal ``area`` with each of K windows: (N, K).

    Coordinates are shifted to the windows' common origin first so float32 clipping stays exact
    to about 1e-4 px^2.
    """
    origin = np.array([min(w.col_off for w in windows), min(w.row_off for w in windows)])
    polys = (np.asarray(corners, dtype=np.float64) - origin).astype(np.float32)
    rects = [(w.corners() - origin).astype(np.float32).reshape(-1, 1, 2) for w in windows]
    out = np.zeros((polys.shape[0], len(windows)), dtype=np.float64)
    for i, poly in enumerate(polys):
        p = poly.reshape(-1, 1, 2)
        for k, rect in enumerate(rects):
            inter = max(float(cv2.intersectConvexConvex(p, rect)[0]), 0.0)
            out[i, k] = inter / (area + windows[k].area - inter)
    return out


def footprint_iou(corners: FloatArray, window: Window) -> float:
    """Intersection over union of one convex footprint polygon and an axis-aligned window."""
    poly = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    area = abs(float(cv2.contourArea(poly)))
    return float(footprint_ious(np.asarray(corners)[None], [window], area)[0, 0])


# ------------------------------------------------------------------------------ footprints
# Rotated square patch footprints as arrays: the positive-area overlap test the leakage report
# of ``splits`` counts with (a footprint is the square :func:`patch_corners` draws).

#: Penetration (px) below which two footprints count as touching, not overlapping.
OVERLAP_EPS = 1e-6

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Footprints:
    """Rotated square footprints: city code, centre (u, v), cos/sin of heading, half-size."""

    city: IntArray
    u: FloatArray
    v: FloatArray
    cos: FloatArray
    sin: FloatArray
    half: FloatArray

    @classmethod
    def from_arrays(
        cls,
        u: ArrayLike,
        v: ArrayLike,
        heading_deg: ArrayLike,
        size: ArrayLike,
        city: ArrayLike | None = None,
    ) -> Footprints:
        """Footprints of patches of side ``size`` at (u, v) with compass headings."""
        uu = np.asarray(u, dtype=np.float64)
        h = np.deg2rad(np.asarray(heading_deg, dtype=np.float64))
        return cls(
            city=np.zeros(len(uu), np.int64) if city is None else np.asarray(city, np.int64),
            u=uu,
            v=np.asarray(v, dtype=np.float64),
            cos=np.cos(h),
            sin=np.sin(h),
            half=np.broadcast_to(np.asarray(size, dtype=np.float64) / 2, uu.shape).copy(),
        )

    def __len__(self) -> int:
        return len(self.u)

    def take(self, idx: IntArray | BoolArray) -> Footprints:
        return Footprints(
            self.city[idx], self.u[idx], self.v[idx], self.cos[idx], self.sin[idx], self.half[idx]
        )


def _pair_overlap(a: Footprints, ia: IntArray, b: Footprints, ib: IntArray) -> BoolArray:
    """Whether footprints ``a[ia]`` and ``b[ib]`` overlap with positive area, pairwise.

    Inscribed circles that intersect accept, bounding circles that do not reject; the rest get
    the separating-axis test on the four edge normals. Projected on a square's own axes, the
    other square of half-size h at relative angle d spans ``h * (|cos d| + |sin d|)``.
    """
    dx = b.u[ib] - a.u[ia]
    dy = b.v[ib] - a.v[ia]
    ha, hb = a.half[ia], b.half[ib]
    d2 = dx * dx + dy * dy
    hit = d2 < (ha + hb - OVERLAP_EPS) ** 2
    maybe = np.flatnonzero(~hit & (d2 < 2.0 * (ha + hb) ** 2))
    if len(maybe):
        dx, dy, ha, hb = dx[maybe], dy[maybe], ha[maybe], hb[maybe]
        ca, sa = a.cos[ia[maybe]], a.sin[ia[maybe]]
        cb, sb = b.cos[ib[maybe]], b.sin[ib[maybe]]
        k = np.abs(ca * cb + sa * sb) + np.abs(sa * cb - ca * sb)
        lim_a = ha + hb * k - OVERLAP_EPS
        lim_b = hb + ha * k - OVERLAP_EPS
        hit[maybe] = (
            (np.abs(dx * ca + dy * sa) < lim_a)
            & (np.abs(dy * ca - dx * sa) < lim_a)
            & (np.abs(dx * cb + dy * sb) < lim_b)
            & (np.abs(dy * cb - dx * sb) < lim_b)
        )
    return hit


def squares_overlap(a: Footprints, b: Footprints) -> BoolArray:
    """Element-wise: does footprint ``a[i]`` overlap ``b[i]`` with positive area?"""
    idx = np.arange(len(a), dtype=np.int64)
    return _pair_overlap(a, idx, b, idx)


_KEY_OFF = 1 << 20


def _cell_key(city: IntArray, gx: IntArray, gy: IntArray) -> IntArray:
    return np.asarray((city << 42) | ((gx + _KEY_OFF) << 21) | (gy + _KEY_OFF), dtype=np.int64)


def overlaps_any(query: Footprints, ref: Footprints, chunk: int = 2048) -> BoolArray:
    """For each query footprint: does it overlap any reference footprint of the same city?

    Reference centres are bucketed on a grid of cells as wide as the largest possible reach
    (the sum of two half-diagonals), so only the 3 x 3 cells around a query can hold a match;
    candidate pairs are tested in vectorised chunks, the query's own cell first, and a query
    that already has a match is not tested again.
    """
    hit = np.zeros(len(query), dtype=bool)
    if not len(query) or not len(ref):
        return hit
    width = 2.0 * math.sqrt(2.0) * float(max(query.half.max(), ref.half.max())) + 1e-6
    rkey = _cell_key(
        ref.city, np.floor(ref.u / width).astype(np.int64), np.floor(ref.v / width).astype(np.int64)
    )
    order = np.argsort(rkey, kind="stable").astype(np.int64)
    skeys = rkey[order]
    qgx = np.floor(query.u / width).astype(np.int64)
    qgy = np.floor(query.v / width).astype(np.int64)
    offsets = [(0, 0)] + [(x, y) for y in (-1, 0, 1) for x in (-1, 0, 1) if (x, y) != (0, 0)]
    for start in range(0, len(query), chunk):
        idx = np.arange(start, min(start + chunk, len(query)), dtype=np.int64)
        for ox, oy in offsets:
            idx = idx[~hit[idx]]
            if not len(idx):
                break
            keys = _cell_key(query.city[idx], qgx[idx] + ox, qgy[idx] + oy)
            lo = np.searchsorted(skeys, keys, "left")
            n = np.searchsorted(skeys, keys, "right") - lo
            total = int(n.sum())
            if not total:
                continue
            qi = np.repeat(idx, n)
            first = np.repeat(lo - (np.cumsum(n) - n), n)
            ri = order[first + np.arange(total)]
            ok = _pair_overlap(query, qi, ref, ri)
            hit[qi[ok]] = True
    return hit
