"""Drop-in albumentations transforms that draw the same values and write the same bytes, faster.

Each is a subclass of the albumentations 2.0.8 transform of the same name (so its parameters,
seeding and applied-parameter record are the stock ones) that overrides only the slow step:

- ``RandomFog``: particles drawn in bulk and discs counted, not blended one by one
  (:mod:`bearing_data.augment.fog`).
- ``RandomShadow``: a shadow darkens its polygon by ``trunc(v * (1 - intensity))``, a function of
  the value alone: one 256-entry table (made by the stock arithmetic) applied inside the polygon's
  mask, not a float multiply of every covered pixel.
- ``RandomRain``: the final ``cv2.multiply`` by the brightness coefficient, a function of the
  value alone too, as a table made by that same ``cv2.multiply``.
- ``RandomSnow`` (``bleach``): the HLS lightness change, a function of the lightness alone, as
  a table made by the stock float32 arithmetic, between the same two colour conversions.
"""

from __future__ import annotations

import importlib
from functools import cache, lru_cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.augment.fog import add_fog, fog_particles

__all__ = [
    "FAST_TRANSFORMS",
    "add_shadow",
    "fast_transform_class",
    "rain_brightness",
    "snow_bleach",
]

#: The albumentations transforms :func:`fast_transform_class` replaces.
FAST_TRANSFORMS: tuple[str, ...] = ("RandomFog", "RandomRain", "RandomShadow", "RandomSnow")


def add_shadow(
    img: NDArray[np.uint8], vertices_list: list[NDArray[np.int32]], intensities: Any
) -> NDArray[np.uint8]:
    """albumentations 2.0.8's ``add_shadow`` (uint8), byte for byte."""
    out = img.copy()
    height, width = out.shape[:2]
    mask = np.zeros((height, width), np.uint8)
    for vertices, intensity in zip(vertices_list, intensities, strict=False):
        darkness = 1 - intensity
        table = np.clip(np.arange(256, dtype=np.uint8) * darkness, 0, 255).astype(np.uint8)
        x, y, w, h = cv2.boundingRect(np.asarray(vertices, np.int32))
        x0, y0, x1, y1 = max(0, x), max(0, y), min(width, x + w), min(height, y + h)
        if x0 >= x1 or y0 >= y1:
            continue
        mask[y0:y1, x0:x1] = 0
        cv2.fillPoly(mask, [vertices], (255,))
        box = out[y0:y1, x0:x1]
        cv2.copyTo(cv2.LUT(box, table), mask[y0:y1, x0:x1], box)
    return out


@lru_cache(maxsize=16)
def _scale_table(coefficient: float) -> NDArray[np.uint8]:
    """Per channel, what ``cv2.multiply`` makes of each value; one table when all agree (a
    one-channel look-up is twice as fast)."""
    ramp = np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], 3, axis=2)
    table = np.asarray(cv2.multiply(ramp, coefficient, dtype=cv2.CV_8U), dtype=np.uint8)
    same = bool((table == table[:, :, :1]).all())
    return np.ascontiguousarray(table[0, :, 0]) if same else table


def rain_brightness(img: NDArray[np.uint8], coefficient: float) -> NDArray[np.uint8]:
    """``cv2.multiply(img, coefficient, dtype=CV_8U)`` of an RGB image, as a table look-up."""
    return np.asarray(cv2.LUT(img, _scale_table(coefficient)), dtype=np.uint8)


@lru_cache(maxsize=64)
def _lightness_table(threshold: float, coefficient: float) -> NDArray[np.uint8]:
    """HLS lightness below ``threshold`` times ``coefficient``, clipped and truncated to uint8
    by the same float32 operations as the stock ``add_snow_bleach``."""
    lightness = np.arange(256, dtype=np.uint8).astype(np.float32)
    lightness[lightness < threshold] *= coefficient
    np.clip(lightness, 0, 255, out=lightness)
    table = np.empty(256, np.uint8)
    table[:] = lightness  # float32 to uint8 as the stock assignment casts it
    return table


def snow_bleach(img: NDArray[np.uint8], snow_point: float, coefficient: float) -> NDArray[np.uint8]:
    """albumentations 2.0.8's ``add_snow_bleach`` (RGB uint8), byte for byte."""
    threshold = (snow_point * 255 / 2) + (255 / 3)
    hls = cv2.cvtColor(img, cv2.COLOR_RGB2HLS)
    lightness = cv2.LUT(cv2.extractChannel(hls, 1), _lightness_table(threshold, coefficient))
    return np.asarray(cv2.cvtColor(cv2.insertChannel(lightness, hls, 1), cv2.COLOR_HLS2RGB))


@cache
def fast_transform_class(alb: Any, name: str) -> Any:
    """The fast subclass of albumentations' transform ``name`` (one of :data:`FAST_TRANSFORMS`)."""
    # Each class keeps the stock name: the applied parameters read it, as they are its own.
    fpixel = importlib.import_module("albumentations.augmentations.pixel.functional")
    if name == "RandomFog":

        class RandomFog(alb.RandomFog):  # type: ignore[misc]
            def get_params_dependent_on_data(
                self, params: dict[str, Any], data: dict[str, Any]
            ) -> dict[str, Any]:
                intensity = self.py_random.uniform(*self.fog_coef_range)
                positions, radiuses = fog_particles(
                    self.py_random, self.random_generator, params["shape"][:2], intensity
                )
                return {
                    "particle_positions": positions,
                    "intensity": intensity,
                    "radiuses": radiuses,
                }

            def apply(
                self,
                img: NDArray[np.uint8],
                particle_positions: NDArray[np.int64],
                radiuses: NDArray[np.int64],
                intensity: float,
                **params: Any,
            ) -> NDArray[np.uint8]:
                return add_fog(img, intensity, self.alpha_coef, particle_positions, radiuses)

        return RandomFog
    if name == "RandomShadow":

        class RandomShadow(alb.RandomShadow):  # type: ignore[misc]
            def apply(
                self,
                img: NDArray[np.uint8],
                vertices_list: list[NDArray[np.int32]],
                intensities: Any,
                **params: Any,
            ) -> NDArray[np.uint8]:
                return add_shadow(img, vertices_list, intensities)

        return RandomShadow
    if name == "RandomRain":

        class RandomRain(alb.RandomRain):  # type: ignore[misc]
            def apply(
                self,
                img: NDArray[np.uint8],
                slant: float,
                drop_length: int,
                rain_drops: NDArray[Any],
                **params: Any,
            ) -> NDArray[np.uint8]:
                out: NDArray[np.uint8] = fpixel.add_rain(
                    img, slant, drop_length, self.drop_width, self.drop_color,
                    self.blur_value, 1.0, rain_drops,
                )  # fmt: skip
                if self.brightness_coefficient != 1.0 and rain_drops.size:
                    out = rain_brightness(out, self.brightness_coefficient)
                return out

        return RandomRain
    if name == "RandomSnow":

        class RandomSnow(alb.RandomSnow):  # type: ignore[misc]
            def apply(
                self, img: NDArray[np.uint8], snow_point: float, *args: Any, **params: Any
            ) -> NDArray[np.uint8]:
                if self.method != "bleach":
                    return np.asarray(super().apply(img, snow_point, *args, **params))
                return snow_bleach(img, snow_point, self.brightness_coeff)

        return RandomSnow
    raise KeyError(name)
