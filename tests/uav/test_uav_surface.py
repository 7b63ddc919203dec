"""The DSM prepared for the ray cast (bearing_data.uav.surface) and the renderer's compiled
finishing and shadow passes (bearing_data.uav.kernels), each against a plain numpy or loop
reference written here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from bearing_data.uav import Surface, UavCamera, ViewParams, kernels
from bearing_data.uav.raycast import cast
from bearing_data.uav.render import FACADE_SHADE, _lut, _shadow_mask
from bearing_data.uav.surface import BLOCK

F32 = NDArray[np.float32]


def _dsm(rows: int, cols: int, seed: int = 0) -> F32:
    rng = np.random.default_rng(seed)
    dsm = rng.uniform(0.0, 2.0, (rows, cols)).astype(np.float32)
    for _ in range(12):
        r, c = (int(x) for x in rng.integers(0, min(rows, cols) - 12, 2))
        dsm[r : r + 11, c : c + 7] = np.float32(rng.uniform(4.0, 30.0))
    return dsm


@pytest.mark.parametrize(("rows", "cols"), [(64, 64), (61, 75), (13, 130)])
def test_block_grids_are_the_max_and_min_of_every_block(rows: int, cols: int) -> None:
    dsm = _dsm(rows, cols)
    s = Surface.of(dsm)
    assert s.bmax.shape == (math.ceil(rows / BLOCK), math.ceil(cols / BLOCK))
    for by in range(s.bmax.shape[0]):
        for bx in range(s.bmax.shape[1]):
            cells = dsm[by * BLOCK : (by + 1) * BLOCK, bx * BLOCK : (bx + 1) * BLOCK]
            assert s.bmax[by, bx] == cells.max() and s.bmin[by, bx] == cells.min()
    assert s.top == float(dsm.max())
    assert np.array_equal(s.dsm, dsm) and (s.rows, s.cols) == dsm.shape


def test_heights_rows_avoid_power_of_two_strides() -> None:
    s = Surface.of(np.zeros((2048, 2048), np.float32))
    row_bytes = s.heights.strides[0]
    assert row_bytes & (row_bytes - 1) != 0  # not a power of two
    assert s.heights.shape[0] % BLOCK == 0 and s.heights.shape[1] % BLOCK == 0


@pytest.mark.parametrize("box", [(0, 0, 64, 64), (3, 5, 17, 29), (40, 1, 41, 2), (8, 8, 16, 16)])
def test_height_range_bounds_the_exact_range(box: tuple[int, int, int, int]) -> None:
    dsm = _dsm(64, 64, seed=3)
    x0, y0, x1, y1 = box
    lo, hi = Surface.of(dsm).height_range(x0, y0, x1, y1)
    cells = dsm[y0:y1, x0:x1]
    assert lo <= cells.min() and hi >= cells.max()
    # ... and no wider than the blocks that cover the box
    cover = dsm[y0 // 8 * 8 : math.ceil(y1 / 8) * 8, x0 // 8 * 8 : math.ceil(x1 / 8) * 8]
    assert (lo, hi) == (float(cover.min()), float(cover.max()))


def test_haze_exponential_matches_libm() -> None:
    a = -np.concatenate([np.linspace(0.0, 1.0, 2001), np.linspace(1.0, 39.9, 2001)])
    ours = np.array([kernels._exp_neg(float(x)) for x in a])
    assert ours[0] == 1.0
    assert np.max(np.abs(ours / np.exp(a) - 1.0)) < 1e-12
    assert kernels._exp_neg(-40.5) == 0.0


def _finish_reference(
    img: NDArray[np.uint8], wall: NDArray[np.uint8], mask: F32, strength: float, dist: F32,
    haze: float, air: NDArray[np.float64], lut: NDArray[np.uint8],
) -> NDArray[np.uint8]:  # fmt: skip
    shade = np.where(wall > 0, FACADE_SHADE, 1.0) * (1.0 - strength * mask)
    t = np.exp(-haze * dist.astype(np.float64) * 1e-3)[..., None]
    tint = np.array([0.9, 0.95, 1.0])
    v = img * (1.0 - tint * (1.0 - shade)[..., None]) * t + air * (1.0 - t)
    idx = np.clip((v + 0.5).astype(np.int64), 0, 255)
    return np.stack([lut[idx[..., k], k] for k in range(3)], axis=-1).astype(np.uint8)


@pytest.mark.parametrize(("haze", "with_mask"), [(0.0, False), (0.3, False), (0.15, True)])
def test_finish_pass_matches_a_numpy_reference(haze: float, with_mask: bool) -> None:
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (48, 40, 3), dtype=np.uint8)
    wall = (rng.random((48, 40)) < 0.2).astype(np.uint8)
    mask = rng.random((48, 40)).astype(np.float32) if with_mask else np.zeros((48, 40), np.float32)
    dist = rng.uniform(150.0, 400.0, (48, 40)).astype(np.float32)
    air = np.array([210.0, 205.0, 200.0])
    lut = _lut(1.1, 0.05, 0.9)
    ref = _finish_reference(img, wall, mask, 0.4, dist, haze, air, lut)
    out = img.copy()
    given = mask if with_mask else np.zeros((0, 0), np.float32)
    kernels.finish_kernel(out, wall, FACADE_SHADE, given, 0.4, dist, haze, air, lut)
    # the exponentials differ in the last bits at most: a rounding tie may go either way
    assert np.abs(out.astype(int) - ref).max() <= 1 and (out != ref).mean() < 1e-3


@pytest.mark.parametrize(("azimuth", "elevation"), [(30.0, 35.0), (200.0, 20.0), (290.0, 55.0)])
def test_shadow_march_stops_early_without_changing_the_mask(
    azimuth: float, elevation: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    dsm = _dsm(400, 400, seed=7)
    s = Surface.of(dsm)
    cam = UavCamera(200.3, 199.6, 0.25, 64, 40.0, 20.0, 60.0)
    p = ViewParams(20.0, 1.0, 0.0, 1.0, 0.0, True, azimuth, elevation, 0.5)
    hits = cast(s, cam)
    early = _shadow_mask(s, hits, p, cam.gsd)
    seen: list[float] = []
    kernel = kernels.shadow_kernel

    def whole_dsm(*args: object) -> None:  # the same march bounded by the DSM's top only
        a = list(args)
        seen.append(float(a[12]))  # type: ignore[arg-type]
        a[3] = np.full_like(s.bmax, s.top)  # no tile stops below the top either
        a[12] = s.top
        kernel(*a)

    monkeypatch.setattr(kernels, "shadow_kernel", whole_dsm)
    full = _shadow_mask(s, hits, p, cam.gsd)
    assert seen and seen[0] <= s.top
    assert (early is None) == (full is None)
    if early is not None and full is not None:
        assert np.array_equal(early, full) and early.max() > 0
