"""Object placement: every district's street blocks populated by its land use.

Objects are laid out block by block in each district's street-grid frame. All random draws
depend only on metre geometry, never on pixels, so the layout is identical across gsd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._blocks import district_extents, street_blocks
from ._builder import BOX_COLS, box_corners
from ._downtown import Downtown
from ._farmland import Farmland
from ._fields import F64
from ._industrial import Industrial
from ._layout import Layout, Use
from ._palette import Materials, Palette
from ._residential import Residential


@dataclass(frozen=True)
class Scene:
    """All placed objects (metres, image frame), each array in drawing order."""

    boxes: F64  # (n, 10), see BOX_COLS
    parcels: list[F64]  # ground polygons (k, 2)
    parcel_attr: F64  # (m, 5): colour, stripe angle, period, amp, line width (0 = rows)
    trees: F64  # (t, 5): x, y, radius, height, colour, sorted by height
    cars: F64  # (c, 6): x, y, angle, length, width, colour
    palette: Palette
    materials: Materials


class _CityBuilder(Residential, Downtown, Industrial, Farmland):
    """The builder with every land use's block layouts."""


def place_objects(rng: np.random.Generator, layout: Layout) -> Scene:
    """Populate every district, then drop buildings that hit arterials, water or neighbours."""
    b = _CityBuilder(layout, rng)
    handlers = {
        Use.DOWNTOWN: b.downtown,
        Use.RESIDENTIAL: b.residential,
        Use.INDUSTRIAL: b.industrial,
        Use.FARMLAND: b.farmland,
    }
    extents = district_extents(layout)
    for district, use in enumerate(layout.districts.use):
        handler = handlers.get(Use(use))
        if handler is not None and np.isfinite(extents[district, 0]):
            for blk in street_blocks(layout, district, extents[district]):
                handler(blk)
    b.scattered_trees()
    fr = layout.frame
    q, line = layout.warped, layout.bisector
    signed = q[..., 0] * line[..., 0] + q[..., 1] * line[..., 1] + line[..., 2]
    b.corridor_cars(signed, layout.districts.art_hw[layout.label].astype(np.float32), 0.002)
    if layout.highway_curve is not None:
        hw = np.full(fr.coarse_shape, layout.highway_hw, np.float32)
        b.corridor_cars(layout.highway, hw, 0.003)

    boxes = np.array(b.boxes, np.float64).reshape(-1, len(BOX_COLS))
    if len(boxes):
        corners = box_corners(boxes).reshape(-1, 2)
        owner = np.repeat(np.asarray(b.bdistrict)[boxes[:, 9].astype(np.intp)], 4)
        ok = (fr.sample_nearest(layout.label, corners[:, 0], corners[:, 1]) == owner) & (
            fr.sample(layout.clear, corners[:, 0], corners[:, 1]) > 0.5
        )
        bad = np.zeros(len(b.bdistrict), bool)
        np.logical_or.at(bad, np.repeat(boxes[:, 9].astype(np.intp), 4), ~ok)
        boxes = boxes[~bad[boxes[:, 9].astype(np.intp)]]

    # Ground parcels may not spill into another district.
    # Corners on arterials, highway or water are fine: those are drawn over the parcel.
    keep = [
        k
        for k, (p, d) in enumerate(zip(b.parcels, b.pdistrict, strict=True))
        if np.all(
            (fr.sample_nearest(layout.label, p[:, 0], p[:, 1]) == d)
            | (fr.sample(layout.clear, p[:, 0], p[:, 1]) < 0.0)
        )
    ]
    parcels = [b.parcels[k] for k in keep]
    trees = np.array(b.trees, np.float64).reshape(-1, 5)
    lobe_ang = rng.uniform(0, 2 * math.pi, (len(trees), 2))
    lobes = np.repeat(trees, 2, axis=0)
    lobes[:, 0] += 0.45 * lobes[:, 2] * np.cos(lobe_ang.ravel())
    lobes[:, 1] += 0.45 * lobes[:, 2] * np.sin(lobe_ang.ravel())
    lobes[:, 2] *= rng.uniform(0.55, 0.75, len(lobes))
    lobes[:, 3] *= 0.92
    trees = np.concatenate([trees, lobes])
    trees = trees[np.argsort(trees[:, 3], kind="stable")]
    return Scene(
        boxes=boxes,
        parcels=parcels,
        parcel_attr=np.array(b.pattr, np.float64).reshape(-1, 5)[keep],
        trees=trees,
        cars=np.array(b.cars, np.float64).reshape(-1, 6),
        palette=b.pal,
        materials=b.mat,
    )
