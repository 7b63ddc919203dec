"""Pure image operations of the weather augmentation: :func:`apply_weather` and its parts.

:func:`apply_weather` is deterministic per seed: every transform of a condition gets its own
seed through albumentations' own ``set_random_seed`` (``A.Compose(seed=...)`` alone would give
every child transform the *same* stream, so brightness and gamma would move together), and
the parameters it actually drew (``save_applied_params=True``) come back as JSON-ready
scalars. albumentations is optional (``pip install 'bearing-data[augment]'``) and imported only
when an image is augmented.
"""

from __future__ import annotations

import os
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bearing_data.augment.fast import FAST_TRANSFORMS, fast_transform_class
from bearing_data.augment.specs import (
    CONDITIONS,
    EVAL_CONDITIONS,
    MIN_SIZE,
    NOMINAL_SIZE,
    SPECS,
    TransformSpec,
)
from bearing_data.errors import MissingDependencyError, ParameterError
from bearing_data.seeds import condition_stream

__all__ = [
    "apply_weather",
    "build_transform",
    "import_albumentations",
    "mixed_condition",
]


def import_albumentations() -> Any:
    """Import albumentations (no update check), or say which extra installs it."""
    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    try:
        import albumentations
    except ImportError as exc:
        raise MissingDependencyError("albumentations", "augment") from exc
    return albumentations


def build_transform(spec: TransformSpec, height: int) -> Any:
    """The albumentations transform of ``spec`` for an image of ``height`` rows (p is 1)."""
    alb = import_albumentations()
    kwargs = dict(spec.kwargs)
    for key in spec.scale_px:
        scaled = round(kwargs[key] * height / NOMINAL_SIZE)
        kwargs[key] = max(1, min(scaled, height - 1))
    fast = spec.name in FAST_TRANSFORMS
    cls = fast_transform_class(alb, spec.name) if fast else getattr(alb, spec.name)
    return cls(**kwargs, p=1.0)


def mixed_condition(seed: int) -> str:
    """The condition the ``mixed`` variant gives a sample with this augmentation seed."""
    rng = np.random.default_rng(condition_stream(seed, "mixed"))
    return CONDITIONS[int(rng.integers(len(CONDITIONS)))]


_CACHE = threading.local()


def _pipeline(condition: str, height: int) -> Any:
    """A Compose for ``condition`` at this image height, cached per thread (seeded per call)."""
    cache: dict[tuple[str, int], Any] = _CACHE.__dict__.setdefault("pipelines", {})
    key = (condition, height)
    if key not in cache:
        alb = import_albumentations()
        transforms = [build_transform(t, height) for t in SPECS[condition].transforms]
        cache[key] = alb.Compose(transforms, p=1.0, seed=0, save_applied_params=True)
    return cache[key]


def _scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _reduce_params(params: dict[str, Any]) -> dict[str, Any]:
    """The applied parameters as JSON scalars.

    Numbers and strings are kept; a list, a 1-D array or an array of points (n x k, k <= 4)
    becomes its length ``n_<key>``, and a list or 1-D array of numbers also its mean
    ``mean_<key>``; images and masks (larger arrays), ``shape`` and ``None`` are dropped.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        value = _scalar(value)
        if key == "shape" or value is None:
            continue
        if isinstance(value, bool | int | float | str):
            out[key] = value
        elif isinstance(value, list | tuple):
            out[f"n_{key}"] = len(value)
            try:
                arr = np.asarray(value)
            except ValueError:  # ragged: a list of shapes
                continue
            if arr.ndim == 1 and arr.size and np.issubdtype(arr.dtype, np.number):
                out[f"mean_{key}"] = float(arr.mean())
        elif isinstance(value, np.ndarray):
            if value.ndim == 1:
                out[f"n_{key}"] = int(value.size)
                if value.size and np.issubdtype(value.dtype, np.number):
                    out[f"mean_{key}"] = float(value.mean())
            elif value.ndim == 2 and value.shape[1] <= 4:
                out[f"n_{key}"] = int(value.shape[0])
    return out


def apply_weather(
    image: NDArray[np.uint8], condition: str, seed: int
) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """``image`` (RGB uint8, H x W x 3) under ``condition``; the parameters actually applied.

    ``mixed`` applies the condition :func:`mixed_condition` picks for ``seed``; ``normal``
    returns a copy and ``{}``. Same image, condition and seed: the same pixels and parameters.
    Parameters are ``{transform: {name: scalar}}``.
    """
    if condition == "normal":
        return image.copy(), {}
    if condition == "mixed":
        condition = mixed_condition(seed)
    if condition not in SPECS:
        raise ParameterError(
            f"unknown weather condition '{condition}'", f"choose from {', '.join(EVAL_CONDITIONS)}"
        )
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ParameterError(
            f"image of shape {image.shape} and type {image.dtype}", "give RGB uint8"
        )
    height, width = image.shape[:2]
    if min(height, width) < MIN_SIZE:
        raise ParameterError(
            f"image of {width}x{height} px is too small to augment",
            f"use images of at least {MIN_SIZE} px",
        )
    pipeline = _pipeline(condition, height)
    seeds = condition_stream(seed, condition).generate_state(
        len(pipeline.transforms) + 1, np.uint64
    )
    # An independent stream per transform. (seeds[0] was the Compose's own; with p = 1 and no
    # choice among its transforms it draws nothing that matters, and seeding it would only
    # seed every transform a second time.)
    for transform, s in zip(pipeline.transforms, seeds[1:], strict=True):
        transform.set_random_seed(int(s))
    data = pipeline(image=np.ascontiguousarray(image))
    params = {name: _reduce_params(p) for name, p in data["applied_transforms"]}
    return np.ascontiguousarray(data["image"], dtype=np.uint8), params
