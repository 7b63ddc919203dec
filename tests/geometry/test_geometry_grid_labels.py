"""Exact expected values of bearing_data.geometry: tile/block indices and bounds (grid),
label formulas and headings (labels), patch corners, warps and overlaps (footprints)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bearing_data.geometry import (
    P_SLOT_OFFSETS,
    BlockIndex,
    GridSpec,
    TileIndex,
    Window,
    angle_difference,
    footprint_iou,
    heading_to_theta,
    heading_to_vector,
    intersection_area,
    normalize_offset,
    patch_affine,
    patch_corners,
    theta_to_heading,
    to_uccs,
    vector_to_heading,
)

GRID = GridSpec(4096, 4096)


def test_reference_grid_counts() -> None:
    assert (GRID.n_tile_rows, GRID.n_tile_cols) == (16, 16)
    assert (GRID.n_blocks_x, GRID.n_blocks_y) == (15, 15)
    assert len(GRID.tiles()) == 256
    assert len(GRID.blocks()) == 225


def test_tile_window_bounds() -> None:
    assert GRID.tile_window(TileIndex(0, 0)).bounds == (0, 0, 256, 256)
    assert GRID.tile_window(TileIndex(3, 12)).bounds == (3072, 768, 3328, 1024)
    assert GRID.tile_window(TileIndex(15, 15)).bounds == (3840, 3840, 4096, 4096)
    with pytest.raises(IndexError):
        GRID.tile_window(TileIndex(16, 0))


def test_block_center_window_and_tiles() -> None:
    b = BlockIndex(block_x=3, block_y=7)
    assert GRID.block_center(b) == (1024.0, 2048.0)
    assert GRID.block_window(b).bounds == (768, 1792, 1280, 2304)
    assert GRID.sampling_window(b).bounds == (896.0, 1920.0, 1152.0, 2176.0)
    p1, p2, p3, p4 = GRID.block_tiles(b)
    assert (p1, p2, p3, p4) == (TileIndex(7, 3), TileIndex(7, 4), TileIndex(8, 3), TileIndex(8, 4))
    cx, cy = GRID.block_center(b)
    for tile, (ox, oy) in zip((p1, p2, p3, p4), P_SLOT_OFFSETS, strict=True):
        tx, ty = GRID.tile_window(tile).center
        assert ((tx - cx) / 128, (ty - cy) / 128) == (ox, oy)
    assert GRID.block_center(BlockIndex(14, 14)) == (3840.0, 3840.0)
    with pytest.raises(IndexError):
        GRID.block_center(BlockIndex(15, 0))


def test_sampling_areas_tile_the_image_except_margin() -> None:
    cover = np.zeros((4096 // 64, 4096 // 64), int)
    for b in GRID.blocks():
        x0, y0, x1, y1 = (int(c) // 64 for c in GRID.sampling_window(b).bounds)
        cover[y0:y1, x0:x1] += 1
    assert (cover[2:-2, 2:-2] == 1).all()  # 128 px margin = 2 cells of 64 px
    assert cover[:2].sum() == cover[-2:].sum() == 0


def test_stride_and_rectangular_grid() -> None:
    g = GridSpec(1536, 1024, tile_size=256, stride_tiles=2)
    assert (g.n_tile_cols, g.n_tile_rows, g.n_blocks_x, g.n_blocks_y) == (6, 4, 3, 2)
    assert g.block_center(BlockIndex(2, 1)) == (1280.0, 768.0)
    assert g.nearest_block(1300, 700) == BlockIndex(2, 1)
    with pytest.raises(ValueError, match="multiple of the tile size"):
        GridSpec(1000, 1024)


def test_label_formulas_exact() -> None:
    assert normalize_offset(1088.0, 1984.0, 1024.0, 2048.0, 128.0) == (0.5, -0.5)
    assert to_uccs(0.5, -0.5) == (0.5, 0.5)
    assert heading_to_theta(0.0) == 0.0
    assert heading_to_theta(90.0) == 270.0
    assert heading_to_theta(270.0) == 90.0
    assert theta_to_heading(30.0) == 330.0
    c, s = heading_to_vector(90.0)  # east: theta 270 -> (0, -1)
    assert c == pytest.approx(0.0, abs=1e-15) and s == -1.0
    c, s = heading_to_vector(270.0)  # west: theta 90 -> (0, 1)
    assert c == pytest.approx(0.0, abs=1e-15) and s == 1.0
    assert float(vector_to_heading(0.0, -1.0)) == pytest.approx(90.0)
    assert float(vector_to_heading(1.0, 0.0)) == 0.0
    assert float(angle_difference(350.0, 10.0)) == 20.0
    assert float(angle_difference(90.0, 270.0)) == 180.0


def test_patch_corners_follow_heading() -> None:
    north = patch_corners(100.0, 200.0, 10.0, 0.0)
    np.testing.assert_allclose(north, [[95, 195], [105, 195], [105, 205], [95, 205]])
    east = patch_corners(100.0, 200.0, 10.0, 90.0)  # patch "up" points to +x
    np.testing.assert_allclose(east, [[105, 195], [105, 205], [95, 205], [95, 195]], atol=1e-12)


def test_patch_affine_pixel_centres() -> None:
    m = patch_affine(10.5, 20.5, 4, 0.0)
    np.testing.assert_allclose(m, [[1, 0, 8.5], [0, 1, 18.5]], atol=1e-12)
    m = patch_affine(10.0, 10.0, 2, 180.0)  # upside down: index (0,0) samples (10.5, 10.5)
    np.testing.assert_allclose(m @ [0, 0, 1], [10.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(m @ [1, 1, 1], [9.0, 9.0], atol=1e-12)


@given(
    st.lists(
        st.tuples(
            st.floats(-1e4, 1e4),
            st.floats(-1e4, 1e4),
            st.sampled_from([16, 255, 256, 512]),
            st.floats(0, 360, exclude_max=True),
        ),
        min_size=1,
        max_size=20,
    )
)
def test_many_poses_give_exactly_what_each_pose_gives(
    poses: list[tuple[float, float, int, float]],
) -> None:
    u, v, size, heading = (np.array(c) for c in zip(*poses, strict=True))
    corners, affines = patch_corners(u, v, size, heading), patch_affine(u, v, size, heading)
    assert corners.shape == (len(poses), 4, 2) and affines.shape == (len(poses), 2, 3)
    assert affines.flags.c_contiguous  # each affines[i] goes straight to OpenCV
    for i, (ui, vi, si, hi) in enumerate(poses):
        assert np.array_equal(corners[i], patch_corners(ui, vi, si, hi))
        assert np.array_equal(affines[i], patch_affine(ui, vi, si, hi))


def test_iou_exact_values() -> None:
    tile = Window(0, 0, 256, 256)
    assert footprint_iou(Window(0, 0, 256, 256).corners(), tile) == 1.0
    assert footprint_iou(patch_corners(256, 256, 256, 0.0), tile) == pytest.approx(1 / 7)
    assert footprint_iou(patch_corners(1000, 1000, 256, 0.0), tile) == 0.0
    # A 45 degree patch centred on the tile corner covers a quarter of its own area there.
    assert intersection_area(patch_corners(256, 256, 256, 45.0), tile) == pytest.approx(
        16384, abs=0.05
    )


def test_window_ops() -> None:
    a, b = Window(0, 0, 10, 10), Window(5, 5, 10, 10)
    assert a.intersection(b) == Window(5, 5, 5, 5)
    assert a.intersection(Window(10, 0, 5, 5)) is None
    assert a.slices() == (slice(0, 10), slice(0, 10))
    with pytest.raises(ValueError, match="whole pixels"):
        Window(0.5, 0, 1, 1).slices()


headings = st.floats(min_value=0.0, max_value=360.0, exclude_max=True, allow_nan=False)


@given(headings)
def test_theta_round_trip(h: float) -> None:
    back = theta_to_heading(heading_to_theta(h))
    assert float(angle_difference(back, h)) < 1e-9


@given(headings)
def test_vector_round_trip(h: float) -> None:
    c, s = heading_to_vector(h)
    assert math.isclose(c * c + s * s, 1.0, rel_tol=1e-12)
    back = float(vector_to_heading(c, s))
    assert 0.0 <= back < 360.0
    assert float(angle_difference(back, h)) < 1e-9


@given(headings, st.floats(0.1, 10.0))
def test_vector_to_heading_ignores_length(h: float, scale: float) -> None:
    c, s = heading_to_vector(h)
    assert float(angle_difference(vector_to_heading(c * scale, s * scale), h)) < 1e-9


@given(st.floats(-1, 1), st.floats(-1, 1), st.integers(0, 14), st.integers(0, 14))
def test_offset_round_trip(xn: float, yn: float, bx: int, by: int) -> None:
    cx, cy = GRID.block_center(BlockIndex(bx, by))
    u, v = cx + xn * GRID.norm_unit, cy + yn * GRID.norm_unit
    x2, y2 = normalize_offset(u, v, cx, cy, GRID.norm_unit)
    assert math.isclose(x2, xn, abs_tol=1e-12) and math.isclose(y2, yn, abs_tol=1e-12)
    assert GRID.nearest_block(u, v) == BlockIndex(bx, by) or max(abs(xn), abs(yn)) >= 0.999
