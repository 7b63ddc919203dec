"""Tests for the synthetic city generator (``bearing_data.sources.synth.generate_city``).

Cities are small (<= 1024 px) and cached per module so the whole file runs in seconds.
Thresholds were set from measured values over several seeds with a wide margin, and each
one fails for a flat, repeated, building-less or axis-aligned image.
"""

from __future__ import annotations

from functools import cache
from itertools import combinations
from typing import Any

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from bearing_data.sources.synth import SyntheticCity, generate_city

SEEDS = (0, 1, 2, 3)


@cache
def city(size: int, gsd: float, seed: int, height: int | None = None) -> SyntheticCity:
    """Memoised generator call (arrays are treated as read-only by the tests)."""
    return generate_city(size, gsd, seed, height=height)


def tiles(img: NDArray[np.generic], n: int) -> list[NDArray[np.generic]]:
    """Non-overlapping n x n tiles in row-major order."""
    h, w = img.shape[:2]
    return [img[y : y + n, x : x + n] for y in range(0, h, n) for x in range(0, w, n)]


def mean_abs_diff(a: NDArray[np.generic], b: NDArray[np.generic]) -> float:
    """Mean absolute difference of two equally shaped images."""
    return float(np.abs(a.astype(np.float32) - b.astype(np.float32)).mean())


def water_mask(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Blue-dominant pixels: the generator's water is the only large region with B >> R, G."""
    r, g, b = (rgb[..., k].astype(np.int16) for k in range(3))
    return ((b > r + 30) & (b > g + 8)).astype(np.uint8)


def component_areas(dsm: NDArray[np.float32], min_height: float = 2.5) -> NDArray[np.int32]:
    """Pixel areas of 4-connected raised structures (buildings, tree clumps)."""
    mask = (dsm > min_height).astype(np.uint8)
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=4)
    return np.asarray(stats[1:, cv2.CC_STAT_AREA], np.int32)


def edge_density(rgb: NDArray[np.uint8]) -> float:
    """Fraction of Canny edge pixels."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    return float((cv2.Canny(grey, 80, 160) > 0).mean())


def test_shapes_dtypes_and_metadata() -> None:
    c = city(512, 0.25, 1)
    assert c.rgb.shape == (512, 512, 3) and c.rgb.dtype == np.uint8
    assert c.dsm.shape == (512, 512) and c.dsm.dtype == np.float32
    assert c.seed == 1 and c.gsd == 0.25
    assert np.isfinite(c.dsm).all() and c.dsm.min() >= 0.0


@pytest.mark.parametrize(("size", "height"), [(768, 300), (256, 512), (256, None)])
def test_non_square_and_small_sizes(size: int, height: int | None) -> None:
    c = city(size, 0.25, 5, height)
    rows = size if height is None else height
    assert c.rgb.shape == (rows, size, 3)
    assert c.dsm.shape == (rows, size)


def test_same_seed_is_byte_identical() -> None:
    a = generate_city(512, 0.25, 7)
    b = generate_city(512, 0.25, 7)
    assert a.rgb.tobytes() == b.rgb.tobytes()
    assert a.dsm.tobytes() == b.dsm.tobytes()


def test_different_seeds_differ() -> None:
    a, b = city(512, 0.25, 1), city(512, 0.25, 2)
    assert mean_abs_diff(a.rgb, b.rgb) > 20.0
    assert not np.array_equal(a.dsm, b.dsm)


def test_independent_of_opencv_thread_count() -> None:
    threads = cv2.getNumThreads()
    try:
        cv2.setNumThreads(1)
        single = generate_city(512, 0.25, 3)
    finally:
        cv2.setNumThreads(threads)
    multi = generate_city(512, 0.25, 3)
    assert single.rgb.tobytes() == multi.rgb.tobytes()
    assert single.dsm.tobytes() == multi.dsm.tobytes()


@pytest.mark.parametrize("seed", SEEDS)
def test_dsm_has_ground_and_raised_structures(seed: int) -> None:
    dsm = city(1024, 0.25, seed).dsm
    assert (dsm == 0).mean() > 0.4  # ground, roads, water and fields are at 0 m
    assert (dsm > 3.0).mean() > 0.03  # buildings and trees exist
    raised = dsm[dsm > 3.0]
    assert raised.std() > 1.0  # heights vary between buildings
    assert len(np.unique(np.round(raised))) > 5


@pytest.mark.parametrize("seed", SEEDS)
def test_image_is_textured_everywhere(seed: int) -> None:
    grey = cv2.cvtColor(city(1024, 0.25, seed).rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    stds = [float(t.std()) for t in tiles(grey, 256)]
    assert min(stds) > 8.0


@pytest.mark.parametrize("seed", SEEDS)
def test_tiles_within_each_512_block_differ(seed: int) -> None:
    rgb = city(1024, 0.25, seed).rgb
    for block in tiles(rgb, 512):
        for a, b in combinations(tiles(block, 256), 2):
            assert mean_abs_diff(a, b) > 10.0


@pytest.mark.parametrize("seed", SEEDS)
def test_no_two_512_blocks_alike(seed: int) -> None:
    blocks = tiles(city(1024, 0.25, seed).rgb, 512)
    for a, b in combinations(blocks, 2):
        assert mean_abs_diff(a, b) > 15.0


@pytest.mark.parametrize("seed", SEEDS)
def test_shadows_fall_to_one_side_of_raised_structures(seed: int) -> None:
    """Ground 3 m beside buildings/trees is much darker in some directions (cast shadows)."""
    c = city(1024, 0.25, seed)
    grey = cv2.cvtColor(c.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    tall = c.dsm > 3.0
    assert tall.mean() > 0.01
    k = round(3.0 / c.gsd)
    means = []
    for angle in np.radians(np.arange(0, 360, 45)):
        dx, dy = round(k * np.cos(angle)), round(k * np.sin(angle))
        beside = np.roll(tall, (dy, dx), axis=(0, 1)) & (c.dsm == 0)
        means.append(float(grey[beside].mean()))
    assert min(means) < 0.85 * max(means)


@pytest.mark.parametrize("seed", [*SEEDS, 11, 12])
def test_water_body_exists(seed: int) -> None:
    mask = water_mask(city(512, 0.25, seed).rgb)
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    assert n > 1
    assert stats[1:, cv2.CC_STAT_AREA].max() > 0.01 * mask.size
    assert (city(512, 0.25, seed).dsm[mask > 0] == 0).mean() > 0.95  # nothing stands in water


@pytest.mark.parametrize("seed", SEEDS)
def test_gsd_scales_structures_at_same_metre_extent(seed: int) -> None:
    fine, coarse = city(1024, 0.25, seed), city(512, 0.5, seed)  # both 256 m wide
    a_fine, a_coarse = component_areas(fine.dsm), component_areas(coarse.dsm)
    ratio = a_coarse.mean() / a_fine.mean()
    assert 0.18 < ratio < 0.38  # areas scale with 1/gsd^2 (ideal 0.25)
    assert abs(len(a_coarse) - len(a_fine)) <= 0.25 * len(a_fine)  # same structures
    down = cv2.resize(fine.dsm, (512, 512), interpolation=cv2.INTER_AREA)
    assert np.corrcoef(down.ravel(), coarse.dsm.ravel())[0, 1] > 0.9


@pytest.mark.parametrize("seed", SEEDS)
def test_coarser_gsd_packs_more_structure_per_pixel(seed: int) -> None:
    fine, coarse = city(1024, 0.25, seed), city(1024, 0.5, seed)  # 256 m vs 512 m
    assert edge_density(coarse.rgb) > 1.3 * edge_density(fine.rgb)


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_road_orientations_are_not_axis_aligned(seed: int) -> None:
    """Over a 1 km city, gradient energy spreads over many directions (rotated grids)."""
    grey = cv2.cvtColor(city(1024, 1.0, seed).rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1)
    mag = np.hypot(gx, gy)
    strong = mag > np.percentile(mag, 90)
    angle = np.degrees(np.arctan2(gy, gx))[strong] % 90.0
    hist, _ = np.histogram(angle, bins=18, range=(0.0, 90.0), weights=mag[strong])
    hist /= hist.sum()
    assert hist[0] + hist[-1] < 0.3  # within 5 degrees of the image axes
    top = int(np.argmax(hist))
    assert hist[[top - 1, top, (top + 1) % 18]].sum() < 0.45  # no single dominant grid


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size": 0}, "size"),
        ({"size": 64, "height": 0}, "size"),
        ({"size": 64, "gsd": 0.0}, "gsd"),
        ({"size": 64, "seed": -1}, "seed"),
    ],
)
def test_invalid_arguments(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        generate_city(**kwargs)
