"""Shared by the UAV tests: the spec without photometric changes, and the PSNR of two images."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray

from bearing_data.recipes import UavHaze, UavPhotometric, UavShadow, UavSpec

Image = NDArray[np.uint8]


@pytest.fixture
def plain() -> UavSpec:
    """A spec without any photometric change: the geometry alone."""
    return UavSpec(
        photometric=UavPhotometric(enabled=False),
        haze=UavHaze(enabled=False),
        shadow=UavShadow(enabled=False),
    )


@pytest.fixture
def psnr() -> Callable[[Image, Image], float]:
    """PSNR in dB of two uint8 images (inf when equal)."""

    def value(a: Image, b: Image) -> float:
        mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
        return math.inf if mse == 0 else 10 * math.log10(255.0**2 / mse)

    return value
