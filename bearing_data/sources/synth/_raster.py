"""Vector rasterisation: parcels, buildings, cars and tree crowns drawn with OpenCV fills.

Objects go into a palette-index raster (``cidx``), a brightness raster (``lum``: roof facet
and window shading), a stripe-id raster (row/corrugation textures) and the DSM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from ._builder import Roof, box_corners
from ._fields import F32, F64, Frame
from ._layout import Layout
from ._placement import Scene

_SHIFT = 4  # sub-pixel bits for cv2 drawing
_CAR_HEIGHT = 1.5
_BOAT_HEIGHT = 1.2
_ROOF_SLOPE = math.radians(30.0)


@dataclass(frozen=True)
class Rasters:
    """The full-resolution rasters that buildings, cars and crowns are drawn into (in place).

    The stripe-id raster is passed on its own: the renderer frees it once the stripe textures
    are applied.
    """

    cidx: NDArray[np.uint16]  # palette index, 0 = ground
    lum: F32  # brightness factor
    dsm: F32  # height above ground (m)

    @classmethod
    def create(cls, frame: Frame) -> Rasters:
        """Empty rasters of the frame (``lum`` uninitialised: the roads pass fills it)."""
        shape = (frame.height, frame.width)
        return cls(
            np.zeros(shape, np.uint16), np.empty(shape, np.float32), np.zeros(shape, np.float32)
        )


def _px(frame: Frame, pts: F64) -> NDArray[np.int32]:
    """Metre polygon -> fixed-point pixel polygon for cv2 (``_SHIFT`` fractional bits)."""
    return np.round(frame.to_px(pts) * (1 << _SHIFT)).astype(np.int32)


def sun_vector(layout: Layout) -> tuple[float, float, float]:
    """Unit vector towards the sun: image x (east), image y (south), up."""
    az, el = layout.sun_azimuth, layout.sun_elevation
    return math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)


def _facet_shade(layout: Layout, nx: float, ny: float) -> float:
    """Brightness of a roof facet sloping down towards horizontal direction (nx, ny)."""
    lx, ly, lz = sun_vector(layout)
    s, c = math.sin(_ROOF_SLOPE), math.cos(_ROOF_SLOPE)
    lambert = (s * (nx * lx + ny * ly) + c * lz) / lz
    return float(np.clip(0.6 + 0.4 * lambert, 0.45, 1.4))


def draw_parcels(
    frame: Frame, scene: Scene, cidx: NDArray[np.uint16], stripe: NDArray[np.uint16]
) -> None:
    """Ground polygons (fields, lots, yards); striped ones get stripe id = parcel index + 1."""
    for k, (poly, attr) in enumerate(zip(scene.parcels, scene.parcel_attr, strict=True)):
        pts = _px(frame, poly)
        cv2.fillPoly(cidx, [pts], int(attr[0]), shift=_SHIFT)
        if attr[3] != 0:
            cv2.fillPoly(stripe, [pts], k + 1, shift=_SHIFT)


def draw_boxes(
    layout: Layout, scene: Scene, r: Rasters, stripe: NDArray[np.uint16], stripe_base: int
) -> list[tuple[float, float]]:
    """Fill buildings into DSM, palette and brightness rasters; returns corrugation stripes."""
    fr = layout.frame
    dsm, cidx, lum = r.dsm, r.cidx, r.lum
    stripes: list[tuple[float, float]] = []
    corners = box_corners(scene.boxes)
    rim = max(1, round(0.3 / fr.gsd))
    for row, quad in zip(scene.boxes, corners, strict=True):
        cx, cy, ln, wd, ang, h, colour, roof = (float(v) for v in row[:8])
        period = float(row[8])
        col = int(colour)
        if Roof(int(roof)) == Roof.TANK:
            centre = tuple(int(v) for v in _px(fr, np.array([cx, cy])))
            radius = round(0.5 * ln / fr.gsd * (1 << _SHIFT))
            for img, val in ((dsm, h), (cidx, col), (lum, 1.0)):
                cv2.circle(img, centre, radius, val, -1, shift=_SHIFT)
            cv2.circle(lum, centre, int(radius * 0.9), 0.85, rim, shift=_SHIFT)
            continue
        pts = _px(fr, quad)
        cv2.fillConvexPoly(dsm, pts, h, shift=_SHIFT)
        cv2.fillConvexPoly(cidx, pts, col, shift=_SHIFT)
        sid = 0
        if period > 0:
            stripes.append((ang, period))
            sid = stripe_base + len(stripes)
        cv2.fillConvexPoly(stripe, pts, sid, shift=_SHIFT)
        if Roof(int(roof)) == Roof.FLAT:
            cv2.fillConvexPoly(lum, pts, 1.0, shift=_SHIFT)
            inner = box_corners(np.array([[cx, cy, ln - 0.5, wd - 0.5, ang]]))[0]
            cv2.polylines(lum, [_px(fr, inner)], True, 1.16, rim, shift=_SHIFT)
        else:
            _pitched(layout, lum, np.array([cx, cy]), ln, wd, ang, Roof(int(roof)))
    return stripes


def _pitched(
    layout: Layout, lum: F32, c: F64, ln: float, wd: float, ang: float, roof: Roof
) -> None:
    """Hip or gable roof facets shaded by the sun, with a darker ridge line."""
    a = np.array([math.cos(ang), math.sin(ang)])
    b = np.array([-a[1], a[0]])
    if wd > ln:
        a, b, ln, wd = b, -a, wd, ln
    p1, p2 = c - ln / 2 * a - wd / 2 * b, c + ln / 2 * a - wd / 2 * b
    p3, p4 = c + ln / 2 * a + wd / 2 * b, c - ln / 2 * a + wd / 2 * b
    r = ln / 2 - wd / 2 if roof == Roof.HIP else ln / 2
    r1, r2 = c - r * a, c + r * a
    facets = [([p1, p2, r2, r1], -b), ([p3, p4, r1, r2], b)]
    if roof == Roof.HIP:
        facets += [([p2, p3, r2], a), ([p4, p1, r1], -a)]
    fr = layout.frame
    for poly, normal in facets:
        shade = _facet_shade(layout, float(normal[0]), float(normal[1]))
        cv2.fillConvexPoly(lum, _px(fr, np.array(poly)), shade, shift=_SHIFT)
    q1, q2 = _px(fr, r1), _px(fr, r2)
    cv2.line(lum, (int(q1[0]), int(q1[1])), (int(q2[0]), int(q2[1])), 0.8, 1, shift=_SHIFT)


def draw_cars(
    layout: Layout, scene: Scene, sdf: F32, r: Rasters, stripe: NDArray[np.uint16]
) -> None:
    """Cars (body, windscreen, rear window) on carriageways and parking lots."""
    fr = layout.frame
    dsm, cidx, lum = r.dsm, r.cidx, r.lum
    lot = scene.materials.arterial
    for x, y, ang, ln, wd, colour in scene.cars:
        ix, iy = int(x / fr.gsd), int(y / fr.gsd)
        if not (0 <= ix < fr.width and 0 <= iy < fr.height) or dsm[iy, ix] > 0:
            continue
        if sdf[iy, ix] > -0.4 and cidx[iy, ix] != lot:
            continue
        body = _px(fr, box_corners(np.array([[x, y, ln, wd, ang]]))[0])
        cv2.fillConvexPoly(dsm, body, _CAR_HEIGHT, shift=_SHIFT)
        cv2.fillConvexPoly(cidx, body, int(colour), shift=_SHIFT)
        cv2.fillConvexPoly(lum, body, 1.0, shift=_SHIFT)
        cv2.fillConvexPoly(stripe, body, 0, shift=_SHIFT)
        ca, sa = math.cos(ang), math.sin(ang)
        for offset, frac_len, shade in ((0.22, 0.2, 0.45), (-0.36, 0.12, 0.55)):
            cx, cy = x + offset * ln * ca, y + offset * ln * sa
            glass = box_corners(np.array([[cx, cy, frac_len * ln, 0.85 * wd, ang]]))[0]
            cv2.fillConvexPoly(lum, _px(fr, glass), shade, shift=_SHIFT)


def draw_boats(layout: Layout, boats: F64, r: Rasters) -> None:
    """Boats on the water (rows x, y, angle, length, width, colour): a hull and a lighter deck."""
    fr = layout.frame
    for x, y, ang, ln, wd, colour in boats:
        hull = _px(fr, box_corners(np.array([[x, y, ln, wd, ang]]))[0])
        cv2.fillConvexPoly(r.dsm, hull, _BOAT_HEIGHT, shift=_SHIFT)
        cv2.fillConvexPoly(r.cidx, hull, int(colour), shift=_SHIFT)
        cv2.fillConvexPoly(r.lum, hull, 1.0, shift=_SHIFT)
        ca, sa = math.cos(ang), math.sin(ang)
        cx, cy = x - 0.1 * ln * ca, y - 0.1 * ln * sa
        deck = box_corners(np.array([[cx, cy, 0.45 * ln, 0.6 * wd, ang]]))[0]
        cv2.fillConvexPoly(r.lum, _px(fr, deck), 1.2, shift=_SHIFT)


def draw_trees(
    layout: Layout, scene: Scene, sdf: F32, dsm: F32
) -> tuple[F32, NDArray[np.uint16], F32]:
    """Crowns not rooted on buildings, roads or water: (canopy height, colour, crown shadow).

    Crowns are ellipsoids lifted on a trunk, so their shadows are drawn explicitly as
    offset ellipses plus a trunk line (a height field would cast them as long bands); the
    crown-shadow raster holds the height below which a surface is darkened.
    """
    fr = layout.frame
    trees = scene.trees
    ix = np.clip((trees[:, 0] / fr.gsd).astype(np.intp), 0, fr.width - 1)
    iy = np.clip((trees[:, 1] / fr.gsd).astype(np.intp), 0, fr.height - 1)
    wet = fr.sample(layout.water, trees[:, 0], trees[:, 1]) < 0.5
    blocked = (dsm[iy, ix] > 0) | (sdf[iy, ix] < 0.3) | wet
    canopy = np.zeros_like(dsm)
    crowns = np.zeros_like(dsm)
    colours = np.zeros(dsm.shape, np.uint16)
    lx, ly, lz = sun_vector(layout)
    horiz = math.hypot(lx, ly)
    ux, uy = -lx / horiz, -ly / horiz  # shadow direction on the ground
    angle = math.degrees(math.atan2(uy, ux))
    unit = (1 << _SHIFT) / fr.gsd
    trunk = max(1, round(0.3 / fr.gsd))
    for x, y, r, h, colour in trees[~blocked]:
        centre = _px(fr, np.array([x, y]))
        c = (int(centre[0]), int(centre[1]))
        radius = round(r * unit)
        cv2.circle(canopy, c, radius, float(h), -1, shift=_SHIFT)
        cv2.circle(colours, c, radius, int(colour), -1, shift=_SHIFT)
        zc, rv = 0.62 * h, 0.38 * h  # crown centre height and vertical semi-axis
        off = zc * horiz / lz * unit
        major = math.sqrt((r * lz) ** 2 + (rv * horiz) ** 2) / lz
        sc = (round(c[0] + off * ux), round(c[1] + off * uy))
        cv2.ellipse(
            crowns, sc, (round(major * unit), radius), angle, 0, 360, zc - rv, -1, shift=_SHIFT
        )
        cv2.line(crowns, c, sc, 1.0, trunk, shift=_SHIFT)
    return canopy, colours, crowns
