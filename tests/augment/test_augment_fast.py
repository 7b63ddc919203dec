"""The fast RandomShadow, RandomRain and RandomSnow: albumentations' own bytes and parameters.

Each condition's transforms (as ``augment`` builds them) against the stock albumentations
classes with the same arguments and the same per-transform seeds.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bearing_data.augment import SPECS, build_transform, import_albumentations
from bearing_data.augment.fast import FAST_TRANSFORMS, add_shadow
from bearing_data.augment.functional import _reduce_params

A = import_albumentations()


def texture(height: int, width: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (max(2, height // 8), max(2, width // 8), 3), np.uint8)
    return np.ascontiguousarray(cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC))


def pipelines(condition: str, height: int) -> tuple[object, object]:
    ours = [build_transform(t, height) for t in SPECS[condition].transforms]
    stock = [
        getattr(A, t.name)(**{**t.kwargs, **{k: getattr(o, k) for k in t.scale_px}}, p=1.0)
        for t, o in zip(SPECS[condition].transforms, ours, strict=True)
    ]
    assert any(type(o).__module__.startswith("bearing_data") for o in ours)
    return (
        A.Compose(stock, seed=0, save_applied_params=True),
        A.Compose(ours, seed=0, save_applied_params=True),
    )


@pytest.mark.parametrize("shape", [(256, 256), (64, 64), (13, 29), (40, 24), (8, 8), (100, 300)])
@pytest.mark.parametrize("condition", ["illumination", "rain", "snow"])
def test_condition_is_albumentations_byte_for_byte(condition: str, shape: tuple[int, int]) -> None:
    img = texture(*shape, seed=sum(shape))
    stock, ours = pipelines(condition, shape[0])
    for seed in range(40):
        for s, o in zip(stock.transforms, ours.transforms, strict=True):
            s.set_random_seed(seed * 31 + 7)
            o.set_random_seed(seed * 31 + 7)
        want, got = stock(image=img), ours(image=img)
        assert got["image"].tobytes() == want["image"].tobytes(), (condition, shape, seed)
        assert [(n, _reduce_params(p)) for n, p in got["applied_transforms"]] == [
            (n, _reduce_params(p)) for n, p in want["applied_transforms"]
        ]


def test_shadow_polygons_past_the_borders_and_overlapping() -> None:
    rng = np.random.default_rng(4)
    for trial in range(80):
        h, w = (int(v) for v in rng.integers(8, 120, 2))
        img = texture(h, w, seed=trial)
        polygons = [
            np.stack([rng.integers(-40, w + 40, 5), rng.integers(-40, h + 40, 5)], 1).astype(
                np.int32
            )
            for _ in range(int(rng.integers(0, 4)))
        ]
        intensities = rng.uniform(0.0, 1.0, len(polygons))
        want = A.augmentations.pixel.functional.add_shadow(img, polygons, intensities)
        assert add_shadow(img, polygons, intensities).tobytes() == want.tobytes(), trial


def test_every_fast_transform_keeps_the_stock_name() -> None:
    names = {t.name for spec in SPECS.values() for t in spec.transforms}
    assert set(FAST_TRANSFORMS) <= names
    for spec in SPECS.values():
        for t in spec.transforms:
            built = build_transform(t, 64)
            assert type(built).__name__ == t.name and isinstance(built, getattr(A, t.name))
