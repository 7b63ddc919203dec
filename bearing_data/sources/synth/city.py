"""Deterministic synthetic city generator: north-up ortho RGB image plus DSM.

The city is built in three stages, each from its own child of ``SeedSequence(seed)``:
a metre-space layout (districts with rotated street grids, arterials, highway, river/lake,
sun), metre-space objects (buildings, fields, trees, cars) and the pixel rasterisation.
Because the first two stages never look at pixels, the same seed and metre extent give the
same city at any gsd.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._compose import render
from ._fields import Frame
from ._layout import build_layout
from ._placement import place_objects

__all__ = ["SyntheticCity", "generate_city"]


@dataclass(frozen=True)
class SyntheticCity:
    """A generated city tile."""

    rgb: np.ndarray  # (H, W, 3) uint8, north-up ortho image, RGB order
    dsm: np.ndarray  # (H, W) float32, surface height above ground (m)
    seed: int
    gsd: float  # metres per pixel


def city_frame(size: int, gsd: float, seed: int, height: int | None) -> Frame:
    """The pixel frame of a city of ``size`` x ``height`` (default square) px at ``gsd``;
    ValueError for non-positive sizes or gsd and for a negative seed."""
    rows = size if height is None else height
    if size < 1 or rows < 1:
        raise ValueError(f"image size must be positive, got {size}x{rows}")
    if not gsd > 0:
        raise ValueError(f"gsd must be positive, got {gsd}")
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    return Frame.create(int(size), int(rows), float(gsd))


def generate_city(
    size: int = 4096, gsd: float = 0.25, seed: int = 0, *, height: int | None = None
) -> SyntheticCity:
    """Deterministic synthetic city ortho image + DSM.

    height defaults to size (square); width = size. Sizes are pixels, gsd is metres/pixel.
    Raises ValueError for non-positive sizes or gsd and for negative seeds.
    """
    frame = city_frame(size, gsd, seed, height)
    layout_seq, objects_seq, render_seq = np.random.SeedSequence(seed).spawn(3)
    layout = build_layout(np.random.default_rng(layout_seq), frame)
    scene = place_objects(np.random.default_rng(objects_seq), layout)
    rgb, dsm = render(np.random.default_rng(render_seq), layout, scene)
    return SyntheticCity(rgb=rgb, dsm=dsm, seed=seed, gsd=float(gsd))
