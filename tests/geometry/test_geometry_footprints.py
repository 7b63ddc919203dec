"""Footprint overlap: the square-overlap test against polygon clipping and brute force."""

from __future__ import annotations

import cv2
import numpy as np

from bearing_data.geometry import Footprints, overlaps_any, patch_corners, squares_overlap
from bearing_data.splits import (
    Ratios,
)

R721 = Ratios(0.7, 0.2, 0.1)


def pair(u1: float, v1: float, h1: float, u2: float, v2: float, h2: float, s: float = 256) -> bool:
    a = Footprints.from_arrays([u1], [v1], [h1], s)
    b = Footprints.from_arrays([u2], [v2], [h2], s)
    return bool(squares_overlap(a, b)[0])


def test_squares_overlap_hand_made() -> None:
    r = 128 * np.sqrt(2)
    assert pair(0, 0, 0, 255.9, 0, 0)  # axis-aligned, overlapping by 0.1 px
    assert not pair(0, 0, 0, 256, 0, 0)  # touching edges: no area
    assert not pair(0, 0, 0, 257, 100, 0)  # bounding circles meet, separated along x
    assert pair(0, 0, 45, 2 * r - 0.5, 0, 45)  # diamonds tip to tip
    assert not pair(0, 0, 45, 2 * r + 0.5, 0, 45)
    assert pair(0, 0, 0, 128 + r - 0.5, 0, 45)  # edge against a tip
    assert not pair(0, 0, 0, 128 + r + 0.5, 0, 45)
    assert not pair(0, 0, 45, 200, 200, 45)  # diamonds side by side along the diagonal
    assert pair(0, 0, 0, 255, 255, 0)  # corner overlap, axis-aligned
    assert pair(0, 0, 30, 0, 0, 75)  # same centre
    assert pair(0, 0, 0, 190, 0, 90, s=128) is False


def test_squares_overlap_agrees_with_polygon_clipping() -> None:
    rng = np.random.default_rng(7)
    n = 3000
    a = Footprints.from_arrays(
        rng.uniform(0, 600, n), rng.uniform(0, 600, n), rng.uniform(0, 360, n),
        rng.choice([64.0, 256.0], n),
    )  # fmt: skip
    b = Footprints.from_arrays(
        rng.uniform(0, 600, n), rng.uniform(0, 600, n), rng.uniform(0, 360, n),
        rng.choice([128.0, 256.0], n),
    )  # fmt: skip
    got = squares_overlap(a, b)
    ca = patch_corners(a.u, a.v, 2 * a.half, np.rad2deg(np.arctan2(a.sin, a.cos)))
    cb = patch_corners(b.u, b.v, 2 * b.half, np.rad2deg(np.arctan2(b.sin, b.cos)))
    checked = 0
    for i in range(n):
        area, _ = cv2.intersectConvexConvex(
            ca[i].astype(np.float32).reshape(-1, 1, 2), cb[i].astype(np.float32).reshape(-1, 1, 2)
        )
        if 0 < area < 0.5:  # too close to touching for float32 clipping to decide
            continue
        checked += 1
        assert got[i] == (area > 0), (i, area)
    assert checked > 0.99 * n
    assert 0.2 < got.mean() < 0.8


def test_overlaps_any_matches_brute_force() -> None:
    rng = np.random.default_rng(11)

    def random_set(n: int) -> Footprints:
        return Footprints.from_arrays(
            rng.uniform(-200, 2000, n), rng.uniform(-200, 2000, n), rng.uniform(0, 360, n),
            rng.choice([64.0, 256.0], n), rng.integers(0, 3, n),
        )  # fmt: skip

    q, r = random_set(400), random_set(300)
    got = overlaps_any(q, r, chunk=64)
    qg, rg = np.meshgrid(np.arange(len(q)), np.arange(len(r)), indexing="ij")
    qi, ri = qg.ravel(), rg.ravel()
    brute = squares_overlap(q.take(qi), r.take(ri)) & (q.city[qi] == r.city[ri])
    want = brute.reshape(len(q), len(r)).any(axis=1)
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < len(q)
    assert not overlaps_any(q, r.take(np.zeros(len(r), bool))).any()
