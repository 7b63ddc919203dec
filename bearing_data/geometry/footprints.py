"""Footprints of rotated patches: corners, the warp that cuts a patch, overlap with tiles, and
the pairwise overlap test of split leakage."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from bearing_data.geometry.grid import Window

__all__ = [
    "OVERLAP_EPS",
    "Footprints",
    "footprint_iou",
    "footprint_ious",
    "intersection_area",
    "overlaps_any",
    "patch_affine",
    "patch_corners",
    "squares_overlap",
]

FloatArray = NDArray[np.float64]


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
    sums = [area + w.area for w in windows]  # the union is this less the intersection
    clip = cv2.intersectConvexConvex
    rows = []
    for p in polys.reshape(polys.shape[0], -1, 1, 2):
        row = []
        for rect, total in zip(rects, sums, strict=True):
            inter = float(clip(p, rect)[0])
            inter = 0.0 if inter < 0.0 else inter  # OpenCV reports no overlap as negative
            row.append(inter / (total - inter))
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(polys.shape[0], len(windows))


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
