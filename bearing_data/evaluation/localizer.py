"""The localizer plug-in interface: what a localizer sees and what it answers.

A localizer gets one query image (the UAV-view or satellite-view patch, BGR) and the block the
UAV believes it is in (:class:`BlockContext`: the four tiles p1..p4 and the block geometry) and
answers a :class:`Prediction`: the position as an image-frame offset from the block centre in
units of ``norm_unit_px`` (``x_norm``/``y_norm`` of CONVENTIONS section 3) and, optionally, the
heading vector ``(cos theta, sin theta)`` with ``theta = (360 - heading) % 360``.

Localizers are made by name through the registry (:mod:`.registry`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import ParameterError
from bearing_data.geometry import BlockIndex

__all__ = ["NO_IMAGE", "BaseLocalizer", "BlockContext", "Localizer", "Pose", "Prediction", "Tiles"]

ImageBGR = NDArray[np.uint8]
#: An empty image, passed as the query to localizers that declare ``uses_images = False``.
NO_IMAGE: ImageBGR = np.zeros((0, 0, 3), dtype=np.uint8)
#: A block's four tiles p1..p4 (top-left, top-right, bottom-left, bottom-right), BGR.
Tiles = tuple[ImageBGR, ImageBGR, ImageBGR, ImageBGR]


@dataclass(frozen=True)
class Pose:
    """A pose on the city image: centre pixel (u, v) and compass heading in degrees."""

    u: float
    v: float
    heading_deg: float


@dataclass(frozen=True)
class BlockContext:
    """The block (RSB) a localizer is asked about, with its four tiles (BGR, p1..p4).

    ``truth`` is the true pose, filled in only for localizers that declare ``uses_truth``
    (oracles used for calibration); a real localizer never sees it.
    """

    city_id: str
    block: BlockIndex
    center: tuple[float, float]
    norm_unit: float
    tile_size: int
    gsd_m: float
    tiles: Tiles | None = None
    truth: Pose | None = None

    @cached_property
    def mosaic(self) -> ImageBGR:
        """The 2x2 tile mosaic (2T x 2T, BGR); the block centre is at (T, T) in it."""
        if self.tiles is None:
            raise ParameterError(
                "this block context was made without tiles", "ask for a localizer with images"
            )
        p1, p2, p3, p4 = self.tiles
        return np.ascontiguousarray(np.vstack([np.hstack([p1, p2]), np.hstack([p3, p4])]))

    @property
    def origin(self) -> tuple[float, float]:
        """City pixel of the mosaic's top-left corner."""
        return (self.center[0] - self.tile_size, self.center[1] - self.tile_size)

    def to_pixel(self, x_norm: float, y_norm: float) -> tuple[float, float]:
        """City pixel of a normalised offset from the block centre."""
        return (self.center[0] + x_norm * self.norm_unit, self.center[1] + y_norm * self.norm_unit)

    def to_norm(self, u: float, v: float) -> tuple[float, float]:
        """Normalised offset (image frame) of a city pixel from the block centre."""
        return ((u - self.center[0]) / self.norm_unit, (v - self.center[1]) / self.norm_unit)


@dataclass(frozen=True)
class Prediction:
    """A localizer's answer: normalised offset (x, y) and heading vector (NaN when it has none).

    ``extra`` holds optional per-sample diagnostics (e.g. ``failed``, ``n_inliers``) that are
    written as extra columns of the predictions file.
    """

    x: float
    y: float
    cos: float = math.nan
    sin: float = math.nan
    extra: Mapping[str, float | int | str | bool] = field(default_factory=dict)

    @property
    def has_heading(self) -> bool:
        """Whether the prediction carries a usable (finite, non-zero) heading vector."""
        return (
            math.isfinite(self.cos)
            and math.isfinite(self.sin)
            and math.hypot(self.cos, self.sin) > 1e-12
        )


@runtime_checkable
class Localizer(Protocol):
    """What the evaluator and the navigation loop call.

    ``has_heading``: whether predictions carry a heading; ``uses_images``: whether ``predict``
    needs the query and the tiles (when False it gets an empty query and no tiles);
    ``uses_truth``: whether it reads ``BlockContext.truth`` (oracles only).
    """

    name: str
    has_heading: bool
    uses_images: bool
    uses_truth: bool

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        """Position and heading of one query relative to its block."""
        ...

    def predict_batch(
        self, queries: Sequence[ImageBGR], blocks: Sequence[BlockContext]
    ) -> list[Prediction]:
        """Predictions for many queries (pairs of query and block), in order."""
        ...


class BaseLocalizer:
    """Convenience base: ``predict_batch`` loops over ``predict``."""

    name = "base"
    has_heading = True
    uses_images = True
    uses_truth = False

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        raise NotImplementedError

    def predict_batch(
        self, queries: Sequence[ImageBGR], blocks: Sequence[BlockContext]
    ) -> list[Prediction]:
        return [self.predict(q, b) for q, b in zip(queries, blocks, strict=True)]
