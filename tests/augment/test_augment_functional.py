"""Weather conditions on images: per-seed determinism, every condition, local fog, seeds."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from bearing_data.augment import (
    CONDITIONS,
    SPECS,
    add_fog,
    apply_weather,
    import_albumentations,
    mixed_condition,
)
from bearing_data.errors import MissingDependencyError, ParameterError
from bearing_data.seeds import weather_seed

A = import_albumentations()


def texture(size: int, width: int | None = None, seed: int = 0) -> np.ndarray:
    """Smooth random RGB texture with some dark and bright areas (like imagery)."""
    rng = np.random.default_rng(seed)
    width = width or size
    coarse = rng.integers(20, 236, (max(2, size // 8), max(2, width // 8), 3), np.uint8)
    return np.ascontiguousarray(cv2.resize(coarse, (width, size), interpolation=cv2.INTER_CUBIC))


# ------------------------------------------------------------------------ conditions
@pytest.mark.parametrize("condition", [*CONDITIONS, "mixed"])
def test_same_seed_same_bytes_other_seed_differs(condition: str) -> None:
    img = texture(256)
    a, pa = apply_weather(img, condition, 123)
    b, pb = apply_weather(img, condition, 123)
    assert a.tobytes() == b.tobytes() and pa == pb
    c, _ = apply_weather(img, condition, weather_seed(5, "other_sample"))
    assert a.tobytes() != c.tobytes()
    assert img.tobytes() == texture(256).tobytes()  # the input is not modified


@pytest.mark.parametrize("size", [(64, 64), (256, 256), (16, 16), (24, 40)])
@pytest.mark.parametrize("condition", CONDITIONS)
def test_every_condition_changes_the_image(condition: str, size: tuple[int, int]) -> None:
    img = texture(*size, seed=3)
    for seed in range(3):
        out, params = apply_weather(img, condition, seed)
        assert out.shape == img.shape and out.dtype == np.uint8
        assert np.abs(out.astype(int) - img).mean() > 0.5
        assert [t.name for t in SPECS[condition].transforms] == list(params)
        json.dumps(params)
        for values in params.values():
            assert all(isinstance(v, bool | int | float | str) for v in values.values())


def test_rain_guard_on_images_smaller_than_the_drop() -> None:
    img = texture(16)
    stock = A.Compose([A.RandomRain(drop_length=20, p=1)], seed=0)
    with pytest.raises(ValueError, match="high"):
        stock(image=img)  # the known albumentations crash the spec guards against
    _, params = apply_weather(img, "rain", 0)
    assert 1 <= params["RandomRain"]["drop_length"] < 16
    _, params = apply_weather(texture(256), "rain", 0)
    assert params["RandomRain"]["drop_length"] == 20


def test_too_small_or_unknown_is_refused() -> None:
    with pytest.raises(ParameterError, match="too small"):
        apply_weather(texture(4), "fog", 0)
    with pytest.raises(ParameterError, match="unknown weather condition"):
        apply_weather(texture(32), "hail", 0)


@pytest.mark.parametrize("size", [(256, 256), (64, 64), (13, 29)])
def test_local_fog_is_byte_identical_to_albumentations(size: tuple[int, int]) -> None:
    img = texture(*size, seed=1)
    for seed in range(4):
        stock = A.Compose([A.RandomFog(fog_coef_range=(0.3, 0.6), alpha_coef=0.1, p=1)], seed=seed)
        want = stock(image=img)["image"]
        params = stock.transforms[0].params
        got = add_fog(img, params["intensity"], 0.1, params["particle_positions"],
                            params["radiuses"])  # fmt: skip
        assert got.tobytes() == want.tobytes()


def test_mixed_is_one_of_the_four_per_seed() -> None:
    img = texture(64)
    picks = {mixed_condition(weather_seed(1, f"s{i}")) for i in range(40)}
    assert picks == set(CONDITIONS)
    s = weather_seed(1, "s0")
    assert apply_weather(img, "mixed", s)[0].tobytes() == (
        apply_weather(img, mixed_condition(s), s)[0].tobytes()
    )


def test_seed_derivation_is_pinned() -> None:
    # numpy's SeedSequence and sha256 are stable: a change here changes every dataset.
    assert weather_seed(42, "34bc_b03_07_s042") == 8127277393887551479
    assert weather_seed(42, "34bc_b03_07_s043") != weather_seed(42, "34bc_b03_07_s042")
    assert weather_seed(43, "34bc_b03_07_s042") != weather_seed(42, "34bc_b03_07_s042")


def test_missing_albumentations_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "albumentations", None)
    with pytest.raises(MissingDependencyError, match=r"bearing-data\[augment\]"):
        import_albumentations()


def test_core_modules_do_not_import_albumentations() -> None:
    code = (
        "import sys, bearing_data.cli.app, bearing_data.preview, bearing_data.augment; "
        "sys.exit('albumentations' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
