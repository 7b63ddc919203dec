"""Labels of a pose: normalised offsets and headings (conventions section 3).

``heading_deg`` is a compass bearing, clockwise from grid north (image up), in [0, 360); the
reference angle ``theta = (360 - heading) % 360`` is counter-clockwise, and the regression
target is ``(cos theta, sin theta)``.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "angle_difference",
    "heading_to_theta",
    "heading_to_vector",
    "normalize_offset",
    "theta_to_heading",
    "to_uccs",
    "vector_to_heading",
    "wrap_degrees",
]

FloatArray = NDArray[np.float64]
_Num = TypeVar("_Num", float, FloatArray)


def normalize_offset(u: _Num, v: _Num, cx: float, cy: float, unit: float) -> tuple[_Num, _Num]:
    """Offset of (u, v) from the block centre in units of ``unit`` pixels, image frame (y down)."""
    return (u - cx) / unit, (v - cy) / unit


def to_uccs(x_norm: _Num, y_norm: _Num) -> tuple[_Num, _Num]:
    """The normalised offset in the Cartesian y-up frame used by the reference code."""
    return x_norm, -y_norm


def wrap_degrees(angle_deg: _Num) -> _Num:
    """An angle in [0, 360): ``%`` alone can return 360.0 for tiny negative inputs."""
    if isinstance(angle_deg, float | int):
        wrapped = float(angle_deg) % 360.0
        return 0.0 if wrapped >= 360.0 else wrapped
    arr = np.mod(angle_deg, 360.0)
    return np.where(arr >= 360.0, 0.0, arr)


def heading_to_theta(heading_deg: _Num) -> _Num:
    """Counter-clockwise reference angle (degrees) of a clockwise compass heading."""
    return wrap_degrees(360.0 - heading_deg)


theta_to_heading = heading_to_theta  # the map is its own inverse


def heading_to_vector(heading_deg: _Num) -> tuple[_Num, _Num]:
    """Regression target (cos theta, sin theta) of a heading."""
    if isinstance(heading_deg, float | int):
        theta = math.radians(heading_to_theta(float(heading_deg)))
        return math.cos(theta), math.sin(theta)
    rad = np.deg2rad(heading_to_theta(heading_deg))
    return np.cos(rad), np.sin(rad)


def vector_to_heading(cos_theta: ArrayLike, sin_theta: ArrayLike) -> FloatArray:
    """Compass heading in [0, 360) of a (cos theta, sin theta) vector of any length."""
    theta = np.rad2deg(np.arctan2(np.asarray(sin_theta, float), np.asarray(cos_theta, float)))
    return np.asarray(heading_to_theta(theta), dtype=np.float64)


def angle_difference(a_deg: ArrayLike, b_deg: ArrayLike) -> FloatArray:
    """Smallest absolute difference between two angles, in [0, 180] degrees."""
    d = np.abs(np.asarray(a_deg, float) - np.asarray(b_deg, float)) % 360.0
    return np.asarray(np.minimum(d, 360.0 - d), dtype=np.float64)
