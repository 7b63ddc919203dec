"""Street blocks: each district's street grid cut into the buildable blocks that touch it."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from ._builder import Block
from ._fields import F64
from ._layout import Layout

__all__ = ["district_extents", "street_blocks"]


def district_extents(layout: Layout) -> F64:
    """Per-district bounding box (x0, x1, y0, y1) in metres of its coarse cells."""
    fr = layout.frame
    xs, ys = fr.coarse_xy()
    rows, cols = layout.label.shape
    flat = layout.label.ravel().astype(np.intp)
    x = np.tile(xs, rows).astype(np.float64)
    y = np.repeat(ys, cols).astype(np.float64)
    n = len(layout.districts.use)
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    for k, coord in enumerate((x, y)):
        np.minimum.at(lo[:, k], flat, coord)
        np.maximum.at(hi[:, k], flat, coord)
    half = 0.5 * fr.cell
    return np.stack([lo[:, 0] - half, hi[:, 0] + half, lo[:, 1] - half, hi[:, 1] + half], 1)


def street_blocks(layout: Layout, district: int, extent: F64) -> Iterator[Block]:
    """Street blocks of one district that have a part in it (district bbox ``extent``)."""
    d, fr = layout.districts, layout.frame
    c, s = math.cos(d.angle[district]), math.sin(d.angle[district])
    su, sv, ou, ov = d.su[district], d.sv[district], d.ou[district], d.ov[district]
    inset = d.hw[district] + d.sw[district]
    margin = 0.5 * math.hypot(su, sv)
    x0, x1, y0, y1 = extent
    xs = np.array([max(x0, 0.0) - margin, min(x1, fr.width_m) + margin])
    ys = np.array([max(y0, 0.0) - margin, min(y1, fr.height_m) + margin])
    cx, cy = np.meshgrid(xs, ys)
    us, vs = cx * c + cy * s, -cx * s + cy * c
    for i in range(math.floor((us.min() - ou) / su), math.ceil((us.max() - ou) / su)):
        for j in range(math.floor((vs.min() - ov) / sv), math.ceil((vs.max() - ov) / sv)):
            uc, vc = ou + (i + 0.5) * su, ov + (j + 0.5) * sv
            x, y = uc * c - vc * s, uc * s + vc * c
            reach = 0.5 * math.hypot(su, sv)
            if not (-reach < x < fr.width_m + reach and -reach < y < fr.height_m + reach):
                continue
            # Keep blocks that have any part in the district (objects are checked later).
            pu = uc + np.array([0.0, -0.35, 0.35, -0.35, 0.35]) * su
            pv = vc + np.array([0.0, -0.35, -0.35, 0.35, 0.35]) * sv
            labels = fr.sample_nearest(layout.label, pu * c - pv * s, pu * s + pv * c)
            if not np.any(labels == district):
                continue
            lu, lv = su - 2 * inset, sv - 2 * inset
            angle = d.angle[district] if lu >= lv else d.angle[district] + 0.5 * math.pi
            ls, lt = max(lu, lv), min(lu, lv)
            ca, sa = math.cos(angle), math.sin(angle)
            ox = x - 0.5 * ls * ca + 0.5 * lt * sa
            oy = y - 0.5 * ls * sa - 0.5 * lt * ca
            yield Block(ox=ox, oy=oy, angle=angle, district=district, ls=ls, lt=lt)
