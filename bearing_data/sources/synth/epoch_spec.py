"""What a synthetic city's query epoch changes: the spec (a ``gap`` preset and/or explicit
parameters) and the parameters it resolves to.

A query epoch is the same layout and objects seen on another date: another sun (cast shadows
move), another season, cars and boats elsewhere, some roofs recoloured, some buildings gone or
new, and another sensor. ``gap`` in [0, 1] maps onto every parameter at once (0: the reference
image itself, byte for byte; 1: the largest change); an explicit parameter overrides the
preset's value. Without ``gap``, explicit parameters change only themselves (the others stay
at the reference's values); an empty spec means ``gap: DEFAULT_GAP``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from bearing_data.errors import ParameterError
from bearing_data.seeds import query_epoch_stream

__all__ = ["DEFAULT_GAP", "EpochParams", "QueryEpochSpec", "resolve_params"]

#: The gap of ``query: {}``: the middle of the scale (see the README's measured curve).
DEFAULT_GAP = 0.5

# (low, high, low inclusive, high inclusive) of each parameter; None = unbounded.
_RANGES: dict[str, tuple[float | None, float | None, bool, bool]] = {
    "gap": (0.0, 1.0, True, True),
    "sun_azimuth_deg": (0.0, 360.0, True, False),
    "sun_elevation_deg": (0.0, 90.0, False, True),
    "season": (0.0, 1.0, True, True),
    "texture": (0.0, 1.0, True, True),
    "transients_moved": (0.0, 1.0, True, True),
    "roofs_recoloured": (0.0, 1.0, True, True),
    "buildings_removed": (0.0, 1.0, True, True),
    "buildings_added": (0.0, 1.0, True, True),
    "blur_px": (0.0, 10.0, True, True),
    "noise": (0.0, 64.0, True, True),
    "exposure": (0.0, None, False, True),
    "white_balance": (-0.5, 0.5, True, True),
    "gamma": (0.0, None, False, True),
    "saturation": (0.0, 2.0, True, True),
    "jpeg_quality": (0.0, 100.0, True, True),
}
_NEUTRAL: dict[str, float] = {
    "season": 0.0,
    "texture": 0.0,
    "transients_moved": 0.0,
    "roofs_recoloured": 0.0,
    "buildings_removed": 0.0,
    "buildings_added": 0.0,
    "blur_px": 0.0,
    "noise": 0.0,
    "exposure": 1.0,
    "white_balance": 0.0,
    "gamma": 1.0,
    "saturation": 1.0,
    "jpeg_quality": 0.0,
}


def _bounds_text(low: float | None, high: float | None, lo_in: bool, hi_in: bool) -> str:
    if high is None:
        return f"{'>=' if lo_in else '>'} {low:g}"
    return f"{'[' if lo_in else '('}{low:g}, {high:g}{']' if hi_in else ')'}"


@dataclass(frozen=True)
class QueryEpochSpec:
    """The recipe's ``synthetic.query``: a ``gap`` preset and/or explicit parameters.

    Sun angles are absolute (degrees clockwise from north; above the horizon); ``season`` 0 is
    the reference's vegetation, 1 winter; ``texture`` is the share of the surface texture
    re-drawn (0 the reference's, 1 another draw: wear, growth, ploughing); the four fractions
    are shares of the reference's cars and buildings (``buildings_added``: new buildings per
    reference building); the sensor
    is a Gaussian blur (``blur_px``, sigma in pixels), white noise (``noise``, std in grey
    levels), a colour transform (``exposure`` gain, ``white_balance`` w: red x (1 + w), blue x
    (1 - w), ``gamma``, ``saturation``) and JPEG compression (``jpeg_quality``, 0 = none).
    """

    gap: float | None = None
    sun_azimuth_deg: float | None = None
    sun_elevation_deg: float | None = None
    season: float | None = None
    texture: float | None = None
    transients_moved: float | None = None
    roofs_recoloured: float | None = None
    buildings_removed: float | None = None
    buildings_added: float | None = None
    blur_px: float | None = None
    noise: float | None = None
    exposure: float | None = None
    white_balance: float | None = None
    gamma: float | None = None
    saturation: float | None = None
    jpeg_quality: int | None = None

    def __post_init__(self) -> None:
        for name, (low, high, lo_in, hi_in) in _RANGES.items():
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"query.{name} {value!r} is not a number", "give a number")
            above = low is None or (value >= low if lo_in else value > low)
            below = high is None or (value <= high if hi_in else value < high)
            if not (math.isfinite(value) and above and below):
                raise ParameterError(
                    f"query.{name} {value:g} is outside {_bounds_text(low, high, lo_in, hi_in)}",
                    f"give query.{name} within {_bounds_text(low, high, lo_in, hi_in)}",
                )
        if self.jpeg_quality is not None and int(self.jpeg_quality) != self.jpeg_quality:
            raise ParameterError(
                f"query.jpeg_quality {self.jpeg_quality} is not a whole number",
                "give a JPEG quality from 1 to 100, or 0 for none",
            )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> QueryEpochSpec:
        """A spec from the recipe's ``query:`` mapping; an unknown key is a ParameterError."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(
                f"query has no key '{unknown[0]}'", f"use one of: {', '.join(sorted(known))}"
            )
        return cls(**data)

    def explicit(self) -> dict[str, float]:
        """The parameters given explicitly (``gap`` excluded)."""
        return {k: v for k, v in asdict(self).items() if k != "gap" and v is not None}

    @property
    def preset_gap(self) -> float:
        """The gap whose preset fills the parameters not given: ``gap``, else 0 when any
        parameter is explicit, else :data:`DEFAULT_GAP`."""
        if self.gap is not None:
            return float(self.gap)
        return 0.0 if self.explicit() else DEFAULT_GAP


@dataclass(frozen=True)
class EpochParams:
    """Every value a query epoch is rendered with (the spec resolved against its city)."""

    gap: float
    sun_azimuth_deg: float
    sun_elevation_deg: float
    season: float
    texture: float
    transients_moved: float
    roofs_recoloured: float
    buildings_removed: float
    buildings_added: float
    blur_px: float
    noise: float
    exposure: float
    white_balance: float
    gamma: float
    saturation: float
    jpeg_quality: int

    def to_dict(self) -> dict[str, float | int]:
        """The values as a JSON-ready mapping."""
        return asdict(self)


def _preset(gap: float, ref_az: float, ref_el: float, seed: int) -> dict[str, float]:
    """The preset's parameters at ``gap``: magnitudes grow linearly with the gap, directions
    (which way the sun turns, brighter or darker, warmer or cooler) are drawn once per city
    from its ``preset`` stream, so a larger gap moves further the same way."""
    rng = np.random.default_rng(query_epoch_stream(seed, "preset"))
    turn, low_sun, el_target, warm = rng.random(4)
    az_shift = (1.0 if turn < 0.5 else -1.0) * 150.0 * gap
    target = 15.0 + 7.0 * el_target if low_sun < 0.5 else 70.0 + 10.0 * el_target
    g = gap
    # A low sun comes with a darker exposure and gamma, a high one with a brighter (winter
    # against summer light), so sun, exposure and gamma move the image the same way; the
    # darker step is larger, as the dark end leaves less room to differ.
    way = -1.0 if low_sun < 0.5 else 1.0
    return {
        "sun_azimuth_deg": (ref_az + az_shift) % 360.0,
        "sun_elevation_deg": ref_el + g * (target - ref_el),
        "season": g,
        "texture": 0.4 * g,
        "transients_moved": min(1.0, 1.5 * g),
        "roofs_recoloured": 0.5 * g,
        "buildings_removed": 0.12 * g,
        "buildings_added": 0.15 * g,
        "blur_px": 1.5 * math.sqrt(g),
        "noise": 8.0 * math.sqrt(g),
        "exposure": math.exp((0.2 if way > 0 else -0.32) * g),
        "white_balance": (0.12 if warm < 0.5 else -0.12) * g,
        "gamma": math.exp(way * 0.12 * g),
        "saturation": 1.0 - 0.45 * g,
        "jpeg_quality": 0.0 if g == 0 else float(round(90 - 60 * g)),
    }


def resolve_params(
    spec: QueryEpochSpec, ref_azimuth_deg: float, ref_elevation_deg: float, seed: int
) -> EpochParams:
    """The parameters of ``spec`` for a city (its seed and its reference sun, in degrees)."""
    gap = spec.preset_gap
    values: dict[str, float] = (
        _preset(gap, ref_azimuth_deg, ref_elevation_deg, seed)
        if gap > 0
        else {
            **_NEUTRAL,
            "sun_azimuth_deg": ref_azimuth_deg,
            "sun_elevation_deg": ref_elevation_deg,
        }
    )
    values.update(spec.explicit())
    return EpochParams(
        gap=gap,
        **{k: float(v) for k, v in values.items() if k != "jpeg_quality"},
        jpeg_quality=int(values["jpeg_quality"]),
    )
