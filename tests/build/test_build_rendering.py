"""The rotated crop against a brute-force reference (PIL rotating the whole image)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from PIL import Image

from bearing_data.build.rendering import (
    block_source,
    block_warps,
    extract_patch,
    footprint_fraction_invalid,
    footprints_window,
    outside_fraction,
    outside_fractions,
    warp_patch,
)
from bearing_data.geometry import Window, patch_affine, patch_corners
from bearing_data.io.codecs import encode_image


@pytest.fixture(scope="module")
def city() -> np.ndarray:
    rng = np.random.default_rng(7)
    noise = rng.random((1024, 1024, 3)).astype(np.float32) * 255
    return np.clip(cv2.GaussianBlur(noise, (0, 0), 2.0) * 4 - 384, 0, 255).astype(np.uint8)


def brute_force_patch(img: np.ndarray, u: float, v: float, heading: float, size: int) -> np.ndarray:
    """Rotate the whole image about the exact sub-pixel centre, then crop axis-aligned."""
    cu, cv = u, v
    cu_i, cv_i = math.floor(u), math.floor(v)
    rotated = Image.fromarray(img).rotate(
        heading,
        resample=Image.Resampling.BILINEAR,
        center=(cu, cv),
        translate=(cu_i - cu, cv_i - cv),
    )
    h = size // 2
    return np.asarray(rotated.crop((cu_i - h, cv_i - h, cu_i + h, cv_i + h)))


def test_rotated_crop_matches_brute_force(city: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    diffs = []
    for _ in range(50):
        u, v = rng.uniform(300, 724, 2)
        heading = rng.uniform(0, 360)
        ours = extract_patch(city, u, v, heading, 256).astype(float)
        ref = brute_force_patch(city, u, v, heading, 256).astype(float)
        diffs.append(np.abs(ours[8:-8, 8:-8] - ref[8:-8, 8:-8]).mean())
    assert max(diffs) <= 1.0, max(diffs)


def test_brute_force_comparison_detects_half_pixel_error(city: np.ndarray) -> None:
    """The tolerance above is tight enough to catch a half-pixel convention slip."""
    ours = extract_patch(city, 500.5, 500.0, 30.0, 256).astype(float)
    ref = brute_force_patch(city, 500.0, 500.0, 30.0, 256).astype(float)
    assert np.abs(ours - ref)[8:-8, 8:-8].mean() > 1.0


def test_axis_aligned_patch_is_a_plain_crop(city: np.ndarray) -> None:
    patch = extract_patch(city, 400.0, 300.0, 0.0, 256)
    np.testing.assert_array_equal(patch, city[172:428, 272:528])


def test_heading_rotated_back_matches_axis_aligned_crop(city: np.ndarray) -> None:
    u, v = 512.0, 512.0
    for heading in (17.0, 90.0, 133.5, 250.0):
        big = extract_patch(city, u, v, heading, 512)
        # Rotating the patch back by the heading (clockwise) restores north-up.
        m = cv2.getRotationMatrix2D((255.5, 255.5), -heading, 1.0)
        back = cv2.warpAffine(big, m, (512, 512), flags=cv2.INTER_LINEAR)
        centre = back[128:384, 128:384].astype(float)
        crop = city[384:640, 384:640].astype(float)
        assert np.abs(centre - crop)[16:-16, 16:-16].mean() < 3.0, heading


def test_heading_puts_the_right_side_up() -> None:
    img = np.zeros((512, 512, 3), np.uint8)
    img[:, 266:] = 255  # bright east part (the patch spans x 224..288)
    patch = extract_patch(img, 256.0, 256.0, 90.0, 64)  # facing east: east is "up"
    assert patch[:20].mean() > 250 and patch[-20:].mean() < 5


def test_outside_and_nodata_fractions() -> None:
    image = Window(0, 0, 1024, 1024)
    assert outside_fraction(patch_corners(512, 512, 256, 33.0), image, 256 * 256) == 0.0
    half_out = outside_fraction(patch_corners(0.0, 512, 256, 0.0), image, 256 * 256)
    assert half_out == pytest.approx(0.5)
    corner_out = outside_fraction(patch_corners(0.0, 0.0, 256, 45.0), image, 256 * 256)
    assert corner_out == pytest.approx(0.75, abs=1e-6)
    valid = np.ones((1024, 1024), bool)
    valid[:, :512] = False
    assert footprint_fraction_invalid(valid, 512.0, 512.0, 0.0, 256) == pytest.approx(0.5)
    assert footprint_fraction_invalid(valid, 800.0, 512.0, 45.0, 256) == 0.0


def test_footprints_window_exact_box() -> None:
    corners = np.stack(
        [patch_corners(500.0, 400.0, 256, 0.0), patch_corners(520.25, 410.5, 256, 0.0)]
    )
    # x from 372 to 648.25, y from 272 to 538.5, widened by 2 px and rounded outwards
    assert footprints_window(corners, Window(0, 0, 1024, 1024)) == Window(370, 270, 281, 271)


def test_footprints_window_refuses_to_reach_past_the_image() -> None:
    corners = patch_corners(130.0, 500.0, 256, 0.0)[None]  # left edge at x = 2, margin -> 0
    assert footprints_window(corners, Window(0, 0, 1024, 1024)) == Window(0, 370, 260, 260)
    corners = patch_corners(129.5, 500.0, 256, 0.0)[None]
    assert footprints_window(corners, Window(0, 0, 1024, 1024)) is None
    rotated = patch_corners(900.0, 500.0, 256, 45.0)[None]  # the rotated corner passes x = 1024
    assert footprints_window(rotated, Window(0, 0, 1024, 1024)) is None


def test_warp_from_footprints_window_matches_the_whole_image(city: np.ndarray) -> None:
    """A block's patches warped from the cached part of the city are the same patches: at most
    1 grey level apart (OpenCV rounds coordinates in float32), nearly all pixels identical."""
    rng = np.random.default_rng(3)
    poses = [(*rng.uniform(384, 640, 2), rng.uniform(0, 360)) for _ in range(30)]
    corners = np.stack([patch_corners(u, v, 256, h) for u, v, h in poses])
    box = footprints_window(corners, Window(0, 0, city.shape[1], city.shape[0]))
    assert box is not None
    part = np.ascontiguousarray(city[box.slices()])
    same = []
    for u, v, h in poses:
        whole = extract_patch(city, u, v, h, 256).astype(int)
        cut = extract_patch(part, u - box.col_off, v - box.row_off, h, 256).astype(int)
        assert np.abs(whole - cut).max() <= 1
        same.append((whole == cut).mean())
    assert min(same) > 0.99


def test_outside_fractions_of_many_footprints_match_one_at_a_time() -> None:
    image = Window(0, 0, 1024, 1024)
    poses = [(512, 512, 33.0), (0.0, 512, 0.0), (0.0, 0.0, 45.0), (1000.0, 900.0, 10.0)]
    corners = np.stack([patch_corners(u, v, 256, h) for u, v, h in poses])
    many = outside_fractions(corners, image, 256 * 256)
    assert many == [outside_fraction(c, image, 256 * 256) for c in corners]
    assert many[0] == 0.0 and many[1] == pytest.approx(0.5) and many[2] == pytest.approx(0.75)


def test_warp_patch_from_a_block_of_affines_is_extract_patch(city: np.ndarray) -> None:
    rng = np.random.default_rng(5)
    u, v = rng.uniform(0, city.shape[1], 12), rng.uniform(0, city.shape[0], 12)
    heading = rng.uniform(0, 360, 12)
    affines = patch_affine(u, v, 64, heading)
    for i in range(12):
        for border in ("constant", "reflect"):
            want = extract_patch(city, u[i], v[i], heading[i], 64, border=border)
            got = warp_patch(city, affines[i], 64, border=border)
            assert np.array_equal(got, want)


@pytest.mark.parametrize("border", ["constant", "reflect"])
def test_patches_from_a_block_source_are_the_bgr_warps(city: np.ndarray, border: str) -> None:
    """A block source (BGRA) gives exactly the pixels and the JPEG and PNG bytes that
    OpenCV's warp of the three-channel crop gives, also for patches that reach past the crop
    (where the border mode decides)."""
    crop = city[100:700, 150:800]  # a strided view, as a block's window of the city is
    source = block_source(crop)
    assert source.flags.c_contiguous
    assert source.shape == (*crop.shape[:2], 4)
    assert np.array_equal(source[..., :3], crop)
    mode = cv2.BORDER_REFLECT_101 if border == "reflect" else cv2.BORDER_CONSTANT
    rng = np.random.default_rng(11)
    reference = np.ascontiguousarray(crop)
    poses = [(*rng.uniform(0, 650, 2), rng.uniform(0, 360)) for _ in range(40)]
    for u, v, h in poses:
        affine = patch_affine(u, v, 128, h)
        want = cv2.warpAffine(reference, affine, (128, 128),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=mode, borderValue=0)  # fmt: skip
        got = warp_patch(source, affine, 128, border=border)
        assert got.shape == (128, 128, 4)
        assert np.array_equal(got[..., :3], want)
        jpeg = cv2.imencode(".jpg", want, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
        assert encode_image(got, "jpg", 95, bgr=True) == jpeg
        assert encode_image(got, "png", bgr=True) == encode_image(want, "png", bgr=True)


def test_a_grey_crop_is_its_own_block_source() -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)[:, ::2]
    source = block_source(grey)
    assert source.flags.c_contiguous and np.array_equal(source, grey)


def test_block_warps_cut_the_part_the_footprints_read() -> None:
    """Inside the image: the BGRA copy of the footprints' window (bilinear's pixel either side
    plus two, by hand: a 16 px patch at (50, 40) reads x 42-58, y 32-48) and matrices shifted
    by its origin; a footprint past the image keeps the whole image and its own matrices."""
    image = np.random.default_rng(3).integers(0, 256, (100, 120, 3), dtype=np.uint8)
    us, vs, hs = np.array([50.0]), np.array([40.0]), np.array([0.0])
    source, affines, box = block_warps(image, patch_corners(us, vs, 16, hs), us, vs, hs, 16)
    assert box == Window(40, 30, 20, 20)
    assert np.array_equal(source[..., :3], image[30:50, 40:60]) and source.shape[2] == 4
    assert np.array_equal(affines, patch_affine(us - 40, vs - 30, 16, hs))
    us = np.array([5.0])
    source, affines, box = block_warps(image, patch_corners(us, vs, 16, hs), us, vs, hs, 16)
    assert box is None and source is image
    assert np.array_equal(affines, patch_affine(us, vs, 16, hs))
