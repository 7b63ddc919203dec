"""The weather conditions: named specs of albumentations transforms and their parameters.

Each condition is a small named spec of albumentations 2.0.8 transforms with parameter ranges
for 256 px patches at 0.25 m/px (a 64 m footprint seen from above); pixel sizes scale with the
image (:data:`NOMINAL_SIZE`). Specs are plain data: :mod:`bearing_data.augment.functional`
builds the transforms, so reading them needs no albumentations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ALBUMENTATIONS_VERSION",
    "CONDITIONS",
    "EVAL_CONDITIONS",
    "MIN_SIZE",
    "NOMINAL_SIZE",
    "SPECS",
    "ConditionSpec",
    "TransformSpec",
]

#: The albumentations release the specs are written and tested against.
ALBUMENTATIONS_VERSION = "2.0.8"
#: The four weather conditions, in the paper's order.
CONDITIONS: tuple[str, ...] = ("illumination", "fog", "rain", "snow")
#: Test-set variants of the paper's robustness table: the four, one of them per sample, none.
EVAL_CONDITIONS: tuple[str, ...] = (*CONDITIONS, "mixed", "normal")
#: Patch height the pixel sizes in the specs are given for (they scale with the image).
NOMINAL_SIZE = 256
#: Smallest image side the conditions accept.
MIN_SIZE = 8


@dataclass(frozen=True)
class TransformSpec:
    """One albumentations transform: its class name and constructor arguments (p is always 1).

    ``scale_px`` names integer arguments given in pixels of a 256 px patch; they are scaled to
    the image height and kept below it (RandomRain fails when ``drop_length >= height``).
    """

    name: str
    kwargs: dict[str, Any]
    scale_px: tuple[str, ...] = ()


@dataclass(frozen=True)
class ConditionSpec:
    """A weather condition: the transforms applied, in order, all of them every time."""

    name: str
    description: str
    transforms: tuple[TransformSpec, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON form for the manifest."""
        return {
            "description": self.description,
            "transforms": [{"name": t.name, **_jsonable(t.kwargs)} for t in self.transforms],
        }


SPECS: dict[str, ConditionSpec] = {
    "illumination": ConditionSpec(
        "illumination",
        "brightness/contrast, exposure (gamma) and one or two cast-shadow polygons",
        (
            TransformSpec(
                "RandomBrightnessContrast",
                {"brightness_limit": (-0.3, 0.3), "contrast_limit": (-0.25, 0.25)},
            ),
            TransformSpec("RandomGamma", {"gamma_limit": (70, 150)}),
            TransformSpec(
                "RandomShadow",
                {
                    "shadow_roi": (0.0, 0.0, 1.0, 1.0),
                    "num_shadows_limit": (1, 2),
                    "shadow_dimension": 5,
                    "shadow_intensity_range": (0.3, 0.6),
                },
            ),
        ),
    ),
    "fog": ConditionSpec(
        "fog",
        "haze of overlapping translucent discs, densest at the centre",
        (TransformSpec("RandomFog", {"fog_coef_range": (0.3, 0.6), "alpha_coef": 0.1}),),
    ),
    "rain": ConditionSpec(
        "rain",
        "slanted grey streaks (20 px at 256 px), slight blur and darkening",
        (
            TransformSpec(
                "RandomRain",
                {
                    "slant_range": (-15.0, 15.0),
                    "drop_length": 20,
                    "drop_width": 1,
                    "drop_color": (200, 200, 200),
                    "blur_value": 3,
                    "brightness_coefficient": 0.8,
                    "rain_type": "heavy",
                },
                scale_px=("drop_length",),
            ),
        ),
    ),
    "snow": ConditionSpec(
        "snow",
        "snow cover: HLS lightness doubled where it is below a drawn threshold (bleach)",
        (
            TransformSpec(
                "RandomSnow",
                {"snow_point_range": (0.2, 0.4), "brightness_coeff": 2.0, "method": "bleach"},
            ),
        ),
    ),
}


def _jsonable(obj: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in obj.items()}
