"""Fog: the same particles and the same bytes as albumentations 2.0.8's own RandomFog.

Expected values come from albumentations itself (``A.RandomFog``, its ``add_fog``) and from the
one-at-a-time draws of Python's and numpy's generators, never from the fast code under test.
"""

from __future__ import annotations

import random

import cv2
import numpy as np
import pytest

from bearing_data.augment import SPECS, build_transform, import_albumentations
from bearing_data.augment.fog import (
    add_fog,
    disc_counts,
    fog_particles,
    fog_particles_stock,
)
from bearing_data.augment.functional import _reduce_params

A = import_albumentations()
FPIXEL = A.augmentations.pixel.functional


def texture(height: int, width: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (max(2, height // 8), max(2, width // 8), 3), np.uint8)
    return np.ascontiguousarray(cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC))


def stock_and_ours(coef: tuple[float, float], alpha: float, seed: int) -> tuple[object, object]:
    """albumentations' RandomFog and bearing-data's, each in a Compose, same seed."""
    kwargs = {"fog_coef_range": coef, "alpha_coef": alpha}
    stock = A.Compose([A.RandomFog(**kwargs, p=1.0)], seed=seed, save_applied_params=True)
    spec = type(SPECS["fog"].transforms[0])("RandomFog", kwargs)
    ours = A.Compose([build_transform(spec, 256)], seed=seed, save_applied_params=True)
    return stock, ours


# Square and not (the bulk draws and their fallback), odd and even sides (the centre is
# (w / 2 - 0.5) truncated), the smallest image the conditions accept, and fog coefficients
# from none to full, where the discs are largest and reach past every border.
CASES = [
    ((256, 256), (0.3, 0.6), 0.1, 60),
    ((256, 256), (0.0, 1.0), 0.08, 40),
    ((255, 255), (0.9, 1.0), 0.3, 12),
    ((64, 64), (0.0, 1.0), 0.1, 150),
    ((63, 63), (1.0, 1.0), 1.0, 40),
    ((13, 29), (0.3, 0.6), 0.1, 150),
    ((40, 24), (0.0, 1.0), 0.5, 150),
    ((8, 8), (0.0, 1.0), 0.1, 150),
    ((100, 300), (0.5, 1.0), 0.1, 12),
]


@pytest.mark.parametrize(("shape", "coef", "alpha", "seeds"), CASES)
def test_fog_is_albumentations_fog_byte_for_byte(
    shape: tuple[int, int], coef: tuple[float, float], alpha: float, seeds: int
) -> None:
    img = texture(*shape, seed=shape[0] * 7 + shape[1])
    for seed in range(seeds):
        stock, ours = stock_and_ours(coef, alpha, seed)
        want, got = stock(image=img), ours(image=img)
        assert got["image"].tobytes() == want["image"].tobytes(), (shape, seed)
        (name_w, params_w), (name_g, params_g) = (
            want["applied_transforms"][0],
            got["applied_transforms"][0],
        )
        assert name_g == name_w == "RandomFog"
        assert _reduce_params(params_g) == _reduce_params(params_w)
        assert np.array_equal(
            np.asarray(params_g["particle_positions"]).reshape(-1, 2),
            np.asarray(params_w["particle_positions"]).reshape(-1, 2),
        )
        assert np.array_equal(params_g["radiuses"], np.asarray(params_w["radiuses"]))
        # both generators are left where albumentations leaves them
        s, o = stock.transforms[0], ours.transforms[0]
        assert s.py_random.random() == o.py_random.random()
        assert s.random_generator.integers(1 << 62) == o.random_generator.integers(1 << 62)


@pytest.mark.parametrize("shape", [(256, 256), (255, 255), (9, 9), (100, 300), (31, 17)])
def test_bulk_draws_are_the_one_at_a_time_draws(shape: tuple[int, int]) -> None:
    for seed in range(30):
        intensity = random.Random(seed).uniform(0.0, 1.0)
        py_a, py_b = random.Random(seed), random.Random(seed)
        gen_a, gen_b = np.random.default_rng(seed), np.random.default_rng(seed)
        pos_a, rad_a = fog_particles_stock(py_a, gen_a, shape, intensity)
        pos_b, rad_b = fog_particles(py_b, gen_b, shape, intensity)
        assert pos_a.tolist() == pos_b.tolist() and rad_a.tolist() == rad_b.tolist()
        assert py_a.getstate() == py_b.getstate()
        assert gen_a.integers(1 << 62) == gen_b.integers(1 << 62)


def test_stock_particles_are_albumentations_particles() -> None:
    """The reference the bulk draws are checked against is itself albumentations' draw."""
    transform = A.RandomFog(fog_coef_range=(0.0, 1.0), alpha_coef=0.1, p=1.0)
    for seed in range(10):
        transform.set_random_seed(seed)
        want = transform.get_params_dependent_on_data({"shape": (64, 48, 3)}, {})
        py, gen = random.Random(seed), np.random.default_rng(seed)
        intensity = py.uniform(0.0, 1.0)
        pos, rad = fog_particles_stock(py, gen, (64, 48), intensity)
        assert intensity == want["intensity"]
        assert pos.tolist() == [list(p) for p in want["particle_positions"]]
        assert rad.tolist() == [int(r) for r in want["radiuses"]]


def test_add_fog_on_discs_over_every_border() -> None:
    """Discs of radius 0 to 30 centred inside, on and far past the borders, many overlapping:
    the same bytes as albumentations' add_fog."""
    rng = np.random.default_rng(11)
    for trial in range(60):
        h, w = (int(v) for v in rng.integers(8, 90, 2))
        img = texture(h, w, seed=trial)
        n = int(rng.integers(0, 200))
        xy = np.stack([rng.integers(-35, w + 35, n), rng.integers(-35, h + 35, n)], axis=1)
        radii = rng.integers(0, 31, n)
        intensity = float(rng.uniform(0.0, 1.0))
        positions = [(int(x), int(y)) for x, y in xy]
        want = FPIXEL.add_fog(img, intensity, 0.1, positions, [int(r) for r in radii])
        got = add_fog(img, intensity, 0.1, xy, radii)
        assert got.tobytes() == want.tobytes(), trial


def test_disc_counts_match_drawn_circles() -> None:
    rng = np.random.default_rng(3)
    h, w = 40, 57
    xy = np.stack([rng.integers(-20, w + 20, 300), rng.integers(-20, h + 20, 300)], axis=1)
    radii = rng.integers(0, 25, 300)
    want = np.zeros((h, w), np.int64)
    for (x, y), r in zip(xy.tolist(), radii.tolist(), strict=True):
        disc = np.zeros((h, w), np.uint8)
        cv2.circle(disc, (x, y), r, 1, -1)
        want += disc
    assert np.array_equal(disc_counts(xy, radii, h, w), want)


def test_no_particles_is_the_blur_alone() -> None:
    img = texture(32, 32, seed=0)
    empty = np.empty((0, 2), np.int64)
    want = FPIXEL.add_fog(img, 0.5, 0.1, [], [])
    assert add_fog(img, 0.5, 0.1, empty, np.empty(0, np.int64)).tobytes() == want.tobytes()
