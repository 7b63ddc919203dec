"""Season of a query epoch: dormant ground vegetation and leaf-off trees.

``season`` runs from 0 (the reference epoch's vegetation) to 1 (winter): green covers turn
the dry brown-grey of dormant grass and bare fields, and deciduous tree species lose their
leaves one after another (a smaller, grey-brown crown of bare branches). Two of the eight
tree species are evergreen and keep their crowns.
"""

from __future__ import annotations

import numpy as np

from ._fields import F32, F64
from ._palette import Palette

__all__ = ["leaf_off_trees", "seasonal"]

_DRY = np.array([1.12, 1.0, 0.78], np.float32)  # dormant vegetation relative to its mean grey
_DRY_LIFT = np.float32(10.0)
_BARE = np.array([118.0, 106.0, 92.0])  # bare branches over the ground below
_EVERGREEN = 2  # species that never drop their leaves
_TURN = 0.3  # season span over which one species goes from full leaf to bare
_SHRINK = 0.45  # crown radius lost when bare


def seasonal(rgb: F32, season: float) -> F32:
    """Colours (..., 3) moved towards their dormant look by ``season`` in [0, 1]; the more
    green-dominant a colour, the more it changes (grey, red and brown colours stay)."""
    rgb = np.asarray(rgb, np.float32)
    green = (rgb[..., 1:2] - np.float32(0.5) * (rgb[..., 0:1] + rgb[..., 2:3])) / np.float32(20.0)
    weight = np.clip(green, 0.0, 1.0) * np.float32(season)
    target = rgb.mean(axis=-1, keepdims=True) * _DRY + _DRY_LIFT
    return np.asarray(np.clip(rgb + weight * (target - rgb), 0.0, 255.0), np.float32)


def leaf_off_trees(
    trees: F64,
    species: tuple[int, ...],
    palette: Palette,
    season: float,
    order: np.random.Generator,
) -> tuple[F64, dict[int, float]]:
    """Trees (rows x, y, radius, height, colour) with the deciduous species' crowns shrunk and
    recoloured towards bare branches; returns them and each species' leaf-off degree.

    A species' degree is ``clip((season - t) / 0.3, 0, 1)`` with thresholds t spread over
    [0, 0.6] in a random species order, so a later season leaves every earlier one's bare
    species bare. New colours are appended to ``palette`` (a copy the caller owns).
    """
    rank = order.permutation(len(species))
    out = trees.copy()
    degrees: dict[int, float] = {}
    deciduous = len(species) - _EVERGREEN
    for k, colour in enumerate(species):
        if rank[k] >= deciduous:
            degrees[colour] = 0.0
            continue
        threshold = 0.6 * rank[k] / max(deciduous - 1, 1)
        degree = float(np.clip((season - threshold) / _TURN, 0.0, 1.0))
        degrees[colour] = degree
        if degree <= 0:
            continue
        leaf = np.asarray(palette.colours[colour], np.float64)
        rgb = leaf + degree * (_BARE - leaf)
        new = palette.add((float(rgb[0]), float(rgb[1]), float(rgb[2])), palette.texture[colour])
        rows = trees[:, 4] == colour
        out[rows, 4] = new
        out[rows, 2] *= 1.0 - _SHRINK * degree
    return out, degrees
