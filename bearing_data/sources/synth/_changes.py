"""Ground changes of a query epoch: buildings removed, added and recoloured, cars moved,
boats on the water, and the change mask that records where they are.

Every choice is drawn per object from its own stream (``seeds.query_epoch_stream``) before
the fraction is applied, so a larger fraction changes a superset of the objects a smaller one
changes: the gap is a knob, not a reshuffle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.seeds import query_epoch_stream

from ._builder import Roof, box_corners
from ._fields import F64
from ._layout import Layout
from ._palette import ROOFS, Palette
from ._placement import Scene
from ._season import leaf_off_trees, seasonal

__all__ = ["SceneEdit", "change_mask", "edit_scene"]

_SHIFT = 4
_OCC_CELL = 0.5  # metres per cell of the occupancy raster new buildings are checked on
_CHUNK = 1024  # candidate new buildings drawn at a time
_GAP_M = 2.0  # clearance of a new building from any other building (m)
_MIN_RECOLOUR = 90.0  # least L1 RGB distance of a new roof colour from the old one
_BOAT_AREA = 2500.0  # water area per boat at transients_moved = 1 (m^2)
_BOATS = ((232, 232, 228), (200, 204, 210), (40, 62, 110), (170, 40, 36), (230, 226, 200))


@dataclass(frozen=True)
class SceneEdit:
    """The query epoch's scene, its boats, and the footprints of everything that changed."""

    scene: Scene
    boats: F64  # (k, 6) like Scene.cars
    changed_boxes: F64  # box rows (BOX_COLS) removed, added or recoloured
    changed_cars: F64  # (cx, cy, length, width, angle) of each moved car, old and new, and boat
    counts: dict[str, int]


def _rng(seed: int, part: str) -> np.random.Generator:
    return np.random.default_rng(query_epoch_stream(seed, part))


def _copy_palette(palette: Palette) -> Palette:
    return Palette(colours=list(palette.colours), texture=list(palette.texture))


def _street_clear(
    layout: Layout, district: NDArray[np.intp], x: F64, y: F64, margin: float
) -> NDArray[np.bool_]:
    """Whether each metre point stays ``margin`` m off its district's grid streets and
    sidewalks (``district`` per point)."""
    d = layout.districts
    c, s = np.cos(d.angle[district]), np.sin(d.angle[district])
    su, sv = d.su[district], d.sv[district]
    u = (x * c + y * s - d.ou[district]) / su
    v = (y * c - x * s - d.ov[district]) / sv
    reach = d.hw[district] + d.sw[district] + margin
    return np.asarray(
        (np.abs(u - np.round(u)) * su > reach) & (np.abs(v - np.round(v)) * sv > reach)
    )


class _Occupancy:
    """Building footprints on a coarse raster, grown by the clearance new buildings keep."""

    def __init__(self, layout: Layout, boxes: F64) -> None:
        fr = layout.frame
        self.cell = max(_OCC_CELL, fr.gsd)
        shape = (math.ceil(fr.height_m / self.cell) + 1, math.ceil(fr.width_m / self.cell) + 1)
        self.grid = np.zeros(shape, np.uint8)
        for quad in box_corners(boxes):
            self.fill(quad)
        grow = 2 * math.ceil(_GAP_M / self.cell) + 1
        self.grid = np.asarray(cv2.dilate(self.grid, np.ones((grow, grow), np.uint8)))

    def _pts(self, quad: F64) -> NDArray[np.int32]:
        return np.round((quad / self.cell - 0.5) * (1 << _SHIFT)).astype(np.int32)

    def fill(self, quad: F64) -> None:
        """Mark a footprint (4, 2 metre corners) as built."""
        cv2.fillConvexPoly(self.grid, self._pts(quad), 1, shift=_SHIFT)

    def free(self, quad: F64) -> bool:
        """Whether a footprint lies inside the raster on unbuilt cells only."""
        px = quad / self.cell
        x0, y0 = np.floor(px.min(axis=0)).astype(int)
        x1, y1 = np.ceil(px.max(axis=0)).astype(int) + 1
        rows, cols = self.grid.shape
        if x0 < 0 or y0 < 0 or x1 > cols or y1 > rows:
            return False
        probe = np.zeros((y1 - y0, x1 - x0), np.uint8)
        local = quad - np.array([x0, y0]) * self.cell
        cv2.fillConvexPoly(probe, self._pts(local), 1, shift=_SHIFT)
        return not bool((probe & self.grid[y0:y1, x0:x1]).any())


def _candidates(
    layout: Layout, templates: F64, n: int, rng: np.random.Generator
) -> tuple[F64, F64]:
    """``n`` candidate new buildings (box rows and corners): each a random template resized
    by 0.85-1.15 and moved 10-80 m, kept only where every corner and the centre lie in the
    image, in the template's district, clear of arterials and water and off grid streets."""
    fr = layout.frame
    cand = templates[rng.integers(len(templates), size=n)]
    dist, ang = rng.uniform(10.0, 80.0, n), rng.uniform(0.0, 2 * math.pi, n)
    district = fr.sample_nearest(layout.label, cand[:, 0], cand[:, 1]).astype(np.intp)
    cand[:, 0] += dist * np.cos(ang)
    cand[:, 1] += dist * np.sin(ang)
    cand[:, 2:4] *= rng.uniform(0.85, 1.15, (n, 2))
    quads = box_corners(cand)
    pts = np.concatenate([quads, cand[:, None, :2]], axis=1).reshape(-1, 2)
    own = np.repeat(district, 5)
    ok = (
        (pts[:, 0] > 0) & (pts[:, 0] < fr.width_m) & (pts[:, 1] > 0) & (pts[:, 1] < fr.height_m)
        & (fr.sample_nearest(layout.label, pts[:, 0], pts[:, 1]) == own)
        & (fr.sample(layout.clear, pts[:, 0], pts[:, 1]) > 1.0)
        & _street_clear(layout, own, pts[:, 0], pts[:, 1], 1.0)
    ).reshape(n, 5).all(axis=1)  # fmt: skip
    return cand[ok], quads[ok]


def _added_buildings(
    layout: Layout, boxes: F64, count: int, rng: np.random.Generator, first_bid: int
) -> F64:
    """``count`` new one-box buildings from :func:`_candidates` that keep 2 m from every
    other building, old or new (fewer when 256 candidates per building run out; the caller
    records how many). Candidates come in fixed chunks, so a smaller count takes a prefix."""
    if count <= 0 or not len(boxes):
        return np.zeros((0, boxes.shape[1]))
    _, first = np.unique(boxes[:, 9], return_index=True)
    occ = _Occupancy(layout, boxes)
    added: list[F64] = []
    for _ in range(math.ceil(256 * count / _CHUNK)):
        for row, quad in zip(*_candidates(layout, boxes[first], _CHUNK, rng), strict=True):
            if not occ.free(quad):
                continue
            occ.fill(quad)
            row[9] = first_bid + len(added)
            added.append(row)
            if len(added) == count:
                return np.array(added)
    return np.array(added).reshape(-1, boxes.shape[1])


def _recolour(
    boxes: F64, picked: NDArray[np.bool_], palette: Palette, rng: np.random.Generator
) -> tuple[F64, NDArray[np.bool_]]:
    """Boxes with the main roof colour of the picked buildings replaced by a roof colour at
    least 90 (L1, RGB) away; returns the boxes and which rows changed."""
    choices = np.array([c for cols in ROOFS.values() for c in cols], np.float64)
    bids = boxes[:, 9].astype(np.intp)
    ids, first = np.unique(bids, return_index=True)
    draws = rng.random(len(ids))
    out = boxes.copy()
    changed = np.zeros(len(boxes), bool)
    added: dict[int, int] = {}
    for bid, row, draw, pick in zip(ids, first, draws, picked, strict=True):
        if not pick:
            continue
        old = int(boxes[row, 6])
        far = np.flatnonzero(
            np.abs(choices - np.asarray(palette.colours[old])).sum(1) > _MIN_RECOLOUR
        )
        k = int(far[int(draw * len(far))]) if len(far) else int(draw * len(choices))
        if k not in added:
            r, g, b = (float(v) for v in choices[k])
            added[k] = palette.add((r, g, b), palette.texture[old])
        rows = (bids == bid) & (boxes[:, 6] == old)
        out[rows, 6] = added[k]
        changed |= rows
    return out, changed


def _moved_cars(cars: F64, fraction: float, palette_cars: tuple[int, ...], p: tuple[float, ...],
                rng: np.random.Generator) -> tuple[F64, NDArray[np.bool_]]:  # fmt: skip
    """Cars with the chosen share shifted 6-40 m along their heading (either way) and given a
    new colour; returns them and which rows moved."""
    n = len(cars)
    draw, shift, way = rng.random(n), rng.uniform(6.0, 40.0, n), rng.integers(2, size=n)
    colours = np.asarray(palette_cars)[rng.choice(len(palette_cars), size=n, p=p)]
    moved = draw < fraction
    out = cars.copy()
    d = np.where(way == 1, shift, -shift)
    out[moved, 0] += d[moved] * np.cos(cars[moved, 2])
    out[moved, 1] += d[moved] * np.sin(cars[moved, 2])
    out[moved, 5] = colours[moved]
    return out, moved


def _boats(layout: Layout, fraction: float, palette: Palette, rng: np.random.Generator) -> F64:
    """Boats moored or under way on the water, off the bridges of arterials and highway,
    headed along the shore's level lines."""
    fr = layout.frame
    area = float((layout.water < -3.0).sum()) * fr.cell * fr.cell
    most = int(area / _BOAT_AREA)
    n_try = 20 * most + 20
    x = rng.uniform(0, fr.width_m, n_try)
    y = rng.uniform(0, fr.height_m, n_try)
    length = rng.uniform(5.0, 14.0, n_try)
    turn = rng.normal(0.0, 0.25, n_try)
    kind = rng.integers(len(_BOATS), size=n_try)
    target = round(fraction * most)
    if target <= 0:
        return np.zeros((0, 6))
    colours = [palette.add((float(r), float(g), float(b)), 0.02) for r, g, b in _BOATS]
    w = fr.sample(layout.water, x, y)
    gx = fr.sample(layout.water, x + 2, y) - fr.sample(layout.water, x - 2, y)
    gy = fr.sample(layout.water, x, y + 2) - fr.sample(layout.water, x, y - 2)
    reach = 0.5 * length + 3.0
    art_hw = layout.districts.art_hw[fr.sample_nearest(layout.label, x, y)]
    off_bridges = (fr.sample(layout.boundary, x, y) - art_hw > reach) & (
        np.abs(fr.sample(layout.highway, x, y)) - layout.highway_hw > reach
    )
    ok = np.flatnonzero((w < -reach) & off_bridges)[:target]
    angle = np.arctan2(gy, gx) + 0.5 * math.pi + turn
    rows = [[x[i], y[i], angle[i], length[i], 0.34 * length[i], colours[kind[i]]] for i in ok]
    return np.array(rows, np.float64).reshape(-1, 6)


def _car_boxes(cars: F64) -> F64:
    """Car rows (x, y, angle, length, width, colour) as box rows (cx, cy, length, width, angle)."""
    return np.ascontiguousarray(cars[:, [0, 1, 3, 4, 2]])


def edit_scene(layout: Layout, scene: Scene, params: dict[str, float], seed: int) -> SceneEdit:
    """The query epoch's scene: the changes of ``params`` applied to the reference ``scene``
    (never modified: arrays and palette are copied)."""
    palette = _copy_palette(scene.palette)
    boxes = scene.boxes
    bids = boxes[:, 9].astype(np.intp)
    ids = np.unique(bids)
    removed_draw = _rng(seed, "buildings-removed").random(len(ids))
    recolour_draw = _rng(seed, "roofs-recoloured").random(len(ids))
    gone = ids[removed_draw < params["buildings_removed"]]
    drop = np.isin(bids, gone)
    pick = (recolour_draw < params["roofs_recoloured"]) & ~np.isin(ids, gone)
    kept, recoloured = _recolour(boxes, pick, palette, _rng(seed, "roof-colours"))
    new = _added_buildings(
        layout,
        boxes,
        round(params["buildings_added"] * len(ids)),
        _rng(seed, "buildings-added"),
        int(ids.max()) + 1 if len(ids) else 0,
    )
    changed_boxes = np.concatenate([boxes[drop], kept[recoloured & ~drop], new])
    query_boxes = np.concatenate([kept[~drop], new])

    mat = scene.materials
    cars, moved = _moved_cars(
        scene.cars, params["transients_moved"], mat.cars, mat.car_p, _rng(seed, "cars")
    )
    boats = _boats(layout, params["transients_moved"], palette, _rng(seed, "boats"))
    trees, _ = leaf_off_trees(
        scene.trees, mat.trees, palette, params["season"], _rng(seed, "season")
    )
    attr = scene.parcel_attr
    if params["season"] > 0 and len(attr):
        for idx in np.unique(attr[:, 0].astype(np.intp)):
            rgb = seasonal(np.asarray(palette.colours[idx], np.float32), params["season"])
            palette.colours[idx] = (float(rgb[0]), float(rgb[1]), float(rgb[2]))
    edited = replace(scene, boxes=query_boxes, cars=cars, trees=trees, palette=palette)
    counts = {
        "buildings": len(ids),
        "buildings_removed": len(gone),
        "buildings_added": len(new),
        "roofs_recoloured": int(pick.sum()),
        "cars": len(cars),
        "cars_moved": int(moved.sum()),
        "boats": len(boats),
    }
    return SceneEdit(
        scene=edited,
        boats=boats,
        changed_boxes=changed_boxes,
        changed_cars=_car_boxes(np.concatenate([scene.cars[moved], cars[moved], boats])),
        counts=counts,
    )


def change_mask(layout: Layout, reference: Scene, edit: SceneEdit) -> NDArray[np.bool_]:
    """Where the ground changed between the epochs (H, W): the footprint of every building
    removed, added or recoloured, of every moved car at its old and its new place and of every
    boat, and the crowns of trees and the cars rooted on a changed building's footprint (one
    epoch hides them under the roof); sun, season and sensor changes are not marked."""
    fr = layout.frame
    mask = np.zeros((fr.height, fr.width), np.uint8)

    def fill(rows: F64) -> None:
        for row, quad in zip(rows, box_corners(rows), strict=True):
            if len(row) > 7 and Roof(int(row[7])) == Roof.TANK:
                centre = np.round((row[:2] / fr.gsd - 0.5) * (1 << _SHIFT)).astype(int)
                radius = round(0.5 * row[2] / fr.gsd * (1 << _SHIFT))
                cv2.circle(mask, (int(centre[0]), int(centre[1])), radius, 1, -1, shift=_SHIFT)
                continue
            pts = np.round((quad / fr.gsd - 0.5) * (1 << _SHIFT)).astype(np.int32)
            cv2.fillConvexPoly(mask, pts, 1, shift=_SHIFT)

    fill(edit.changed_boxes)
    built = mask.copy()
    fill(edit.changed_cars)

    def rooted(rows: F64) -> NDArray[np.bool_]:
        ix = np.clip((rows[:, 0] / fr.gsd).astype(np.intp), 0, fr.width - 1)
        iy = np.clip((rows[:, 1] / fr.gsd).astype(np.intp), 0, fr.height - 1)
        return built[iy, ix] > 0

    fill(_car_boxes(reference.cars[rooted(reference.cars)]))
    for x, y, r, *_ in reference.trees[rooted(reference.trees)]:
        unit = 1 << _SHIFT
        centre = (round((x / fr.gsd - 0.5) * unit), round((y / fr.gsd - 0.5) * unit))
        cv2.circle(mask, centre, round(r / fr.gsd * unit), 1, -1, shift=_SHIFT)
    return mask.astype(bool)
