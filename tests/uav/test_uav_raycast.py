"""The compiled DSM ray cast (bearing_data.uav.raycast) against an independent brute-force ray
caster, and the compiled kernels' cache location (bearing_data.uav.jit).

The reference walks every pixel's ray down in 1 cm height steps with numpy, from the camera
model's own ray directions (``UavCamera.ray_directions``), and stops at the first step at or
below the DSM column under it (the DSM is a field of square columns: city pixel (c, r) covers
[c, c + 1) x [r, r + 1) in continuous city pixels).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import bearing_data.uav.jit as jit
from bearing_data.uav import Surface, UavCamera, kernels, raycast
from bearing_data.uav.raycast import cast

F32 = NDArray[np.float32]
GSD = 0.25
DZ = 0.01


def _scene(seed: int) -> F32:
    """A 320 px DSM over flat ground at 0 m: boxes of many sizes and heights, one-pixel poles,
    and ramps (roofs that are not plateaus)."""
    rng = np.random.default_rng(seed)
    dsm = np.zeros((320, 320), np.float32)
    for _ in range(14):
        w, h = (int(x) for x in rng.integers(2, 40, 2))
        c, r = (int(x) for x in rng.integers(40, 280 - 40, 2))
        dsm[r : r + h, c : c + w] = np.float32(rng.uniform(3.0, 30.0))
    for _ in range(8):
        c, r = (int(x) for x in rng.integers(60, 260, 2))
        dsm[r, c] = np.float32(rng.uniform(10.0, 25.0))
    for _ in range(3):
        c, r = (int(x) for x in rng.integers(60, 220, 2))
        dsm[r : r + 30, c : c + 20] = np.linspace(4.0, 16.0, 20, dtype=np.float32)[None, :]
    return dsm


def _brute_force(dsm: F32, cam: UavCamera) -> F32:
    """Height of every pixel's first hit, by 1 cm steps down from above the highest column."""
    n = cam.size
    px, py = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    d = cam.ray_directions(px, py)
    c = cam.center
    z_hit = np.full((n, n), np.nan)
    rows, cols = dsm.shape
    for z in np.arange(float(dsm.max()) + 0.01, -DZ, -DZ):
        s = (z - c[2]) / d[..., 2]
        col = np.floor(cam.u + (c[0] + s * d[..., 0]) / cam.gsd).astype(int)
        row = np.floor(cam.v - (c[1] + s * d[..., 1]) / cam.gsd).astype(int)
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        h = np.where(inside, dsm[row.clip(0, rows - 1), col.clip(0, cols - 1)], 0.0)
        z_hit[np.isnan(z_hit) & (z <= h)] = z
    return np.nan_to_num(z_hit, nan=0.0).astype(np.float32)


@pytest.mark.parametrize(
    ("seed", "tilt", "heading"),
    [(0, 0.0, 0.0), (1, 15.0, 37.0), (2, 25.0, 200.0), (3, 30.0, 301.0)],
)
def test_cast_agrees_with_a_brute_force_ray_caster(seed: int, tilt: float, heading: float) -> None:
    dsm = _scene(seed)
    cam = UavCamera(160.3, 161.7, GSD, 64, heading, tilt, 60.0)
    hits = cast(Surface.of(dsm), cam)
    ref = _brute_force(dsm, cam)
    # The reference stops within one step below the exact hit (on a wall) or at most one step
    # below a roof; the two may also part where a ray grazes a column's corner.
    agree = np.abs(hits.z - ref) <= 1.5 * DZ
    assert agree.mean() >= 0.995, f"{(~agree).sum()} of {agree.size} pixels differ"
    assert (hits.z > 1.0).mean() > 0.05  # the view sees roofs, not only the ground
    assert ((hits.z >= 0.0) & (hits.z <= dsm.max())).all()


def _sparse_scene(seed: int, low_m: float) -> F32:
    """A 320 px DSM of mostly level ground at 0 m: three tall boxes and forty low things up
    to ``low_m`` (kerbs, cars, walls), so a view's pixel tiles see level ground only, low
    things, or a tall box."""
    rng = np.random.default_rng(seed)
    dsm = np.zeros((320, 320), np.float32)
    for _ in range(3):
        c, r = (int(x) for x in rng.integers(60, 240, 2))
        dsm[r : r + 16, c : c + 12] = np.float32(rng.uniform(10.0, 25.0))
    for _ in range(40):
        c, r = (int(x) for x in rng.integers(0, 317, 2))
        low = dsm[r : r + 3, c : c + 3]
        low[low == 0.0] = np.float32(rng.uniform(0.05, low_m))
    return dsm


def _cast_with_block_maxima(surface: Surface, bmax: F32, cam: UavCamera) -> list[np.ndarray]:
    """``raycast.cast`` over ``surface`` with other block maxima (``bmax``): the height range
    under the view, and so every ray's start, as ``cast`` has them."""
    z_bot, z_top, _, flat = raycast._view_range(surface, cam)
    assert not flat
    return list(raycast._run_cast(surface, bmax, cam, z_bot, z_top, flat))


@pytest.mark.parametrize(
    ("seed", "tilt", "heading", "size", "low_m"),
    [
        (0, 0.0, 0.0, 64, 2.5),
        (1, 15.0, 37.0, 128, 2.5),
        (2, 25.0, 200.0, 128, 2.5),
        (3, 30.0, 301.0, 96, 2.5),
        (4, 20.0, 120.0, 128, 0.3),
    ],
)
def test_skipping_blocks_and_starting_low_change_no_hit(
    seed: int, tilt: float, heading: float, size: int, low_m: float
) -> None:
    """Rays skip blocks whose highest column they pass above, start just above the highest
    column their pixel tile can reach, and are not traced where that is the level ground:
    with every block claiming the DSM's top (no block skipped, every ray traced from the top)
    the hits are the same, to the bit."""
    surface = Surface.of(_sparse_scene(seed, low_m))
    cam = UavCamera(160.3, 161.7, GSD, size, heading, tilt, 60.0)
    fast = _cast_with_block_maxima(surface, surface.bmax, cam)
    slow = _cast_with_block_maxima(surface, np.full_like(surface.bmax, surface.top), cam)
    for a, b in zip(fast, slow, strict=True):
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    assert size > kernels.CAST_TILE  # several tiles, each with its own start
    z = fast[2]
    assert (z == 0.0).mean() > 0.5 and ((z > 0.0) & (z <= low_m)).any()  # ground, low things


def test_cast_over_flat_ground_meets_the_plane() -> None:
    cam = UavCamera(500.0, 500.0, GSD, 64, 80.0, 20.0, 60.0, ground_m=3.0)
    hits = cast(None, cam)
    n = cam.size
    px, py = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    ground = cam.ground_hits(px, py)
    x, y = cam.local_to_city(ground[..., 0], ground[..., 1])
    assert np.allclose(hits.mx, x - 0.5, atol=1e-3) and np.allclose(hits.my, y - 0.5, atol=1e-3)
    assert np.allclose(hits.z, 3.0) and not hits.wall.any()
    dist = np.linalg.norm(ground - cam.center, axis=-1)
    assert np.allclose(hits.dist_m, dist, rtol=1e-5)


def test_kernel_cache_falls_back_to_a_temporary_folder(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(jit.numba.config, "CACHE_DIR", "")
    monkeypatch.setattr(jit.tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.setattr(jit, "_writable", lambda folder: False)
    jit._ensure_cache_dir()
    assert str(tmp_path / "bearing-data-numba") == jit.numba.config.CACHE_DIR
    monkeypatch.setattr(jit, "_writable", lambda folder: True)
    monkeypatch.setattr(jit.numba.config, "CACHE_DIR", "")
    jit._ensure_cache_dir()  # a writable __pycache__: numba's own choice stands
    assert jit.numba.config.CACHE_DIR == ""
