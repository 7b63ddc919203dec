"""Full-resolution road layer: street grids, arterials, highway, markings, kerbs, sidewalks.

Roads are evaluated analytically per pixel from distance fields rather than drawn as
polylines: each district's grid coordinates (in block units) are linear, so they are
computed on the coarse grid and upsampled exactly; distances to the nearest grid line give
road surfaces, kerbs and anti-aliased paint at any gsd.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from ._fields import F32, Raster, coverage, strips
from ._layout import Layout
from ._palette import Materials

_LINE_W = 0.15  # painted line width (m)
_LANE_W = 3.6  # highway lane width (m)
_MEDIAN = 1.3  # half-width of the highway median incl. its edge line offset (m)


def _frac(t: F32) -> F32:
    """Fractional part, t - floor(t) (much faster than np.mod)."""
    return t - np.floor(t)


def _line_dist(t: F32, pitch: F32) -> F32:
    """Distance (m) to the nearest integer of t, where t is in units of ``pitch`` metres."""
    f = _frac(t)
    f -= np.float32(0.5)
    np.abs(f, out=f)
    return (np.float32(0.5) - f) * pitch


class _Coarse:
    """Coarse per-cell inputs of the road layer, upsampled strip by strip."""

    def __init__(self, layout: Layout, mat: Materials) -> None:
        fr, ds, lab = layout.frame, layout.districts, layout.label
        xs, ys = fr.coarse_xy()
        c = np.cos(ds.angle)[lab].astype(np.float32)
        s = np.sin(ds.angle)[lab].astype(np.float32)
        qx, qy = xs[None, :], ys[:, None]
        self.frame = fr
        # Grid coordinates in block units are linear inside a district, so linear
        # upsampling is exact there; district seams are hidden under the arterials.
        self.linear = {
            "u": ((qx * c + qy * s - ds.ou[lab]) / ds.su[lab]).astype(np.float32),
            "v": ((qy * c - qx * s - ds.ov[lab]) / ds.sv[lab]).astype(np.float32),
            "water": layout.water,
            "warped": layout.warped,
            "hwy": layout.highway,
            "path": layout.path,
            # Widths blend over one cell where districts meet, so edges do not step.
            "sw": np.ascontiguousarray(ds.sw[lab], np.float32),
            "art_hw": np.ascontiguousarray(ds.art_hw[lab], np.float32),
        }
        self.nearest = {
            name: np.ascontiguousarray(values[lab], np.float32)
            for name, values in (
                ("su", ds.su),
                ("sv", ds.sv),
                ("hw", ds.hw),
                ("marked", ds.marked),
                ("crosswalk", ds.crosswalk),
            )
        }
        self.bisector = layout.bisector
        self.boundary = layout.boundary
        self.asphalt = np.ascontiguousarray(mat.asphalt[lab], np.uint16)
        self.sidewalk = np.ascontiguousarray(mat.sidewalk[ds.use][lab], np.uint16)

    def rows(self, a: int, b: int) -> dict[str, Raster]:
        """All inputs for pixel rows [a, b)."""
        up = self.frame.upsample
        out = {k: up(v, cv2.INTER_LINEAR, (a, b)) for k, v in self.linear.items()}
        out |= {k: up(v, cv2.INTER_NEAREST, (a, b)) for k, v in self.nearest.items()}
        # A boundary line is constant across its boundary, so evaluating it per pixel at the
        # (smooth) warped coordinates gives an exact, kink-free distance. Where the nearest
        # boundary line changes (near junctions) the lines of the four surrounding cells
        # differ and each can only overestimate, as the interpolated distance does at the
        # kink: the smallest of all five estimates is used.
        q = out.pop("warped")
        bnd = up(self.boundary, cv2.INTER_LINEAR, (a, b))
        for shift in ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)):
            line = up(self.bisector, cv2.INTER_NEAREST, (a, b), shift)
            dist = q[..., 0] * line[..., 0] + q[..., 1] * line[..., 1] + line[..., 2]
            np.minimum(bnd, np.abs(dist), out=bnd)
        out["bnd"] = bnd
        out["hwy"] = np.abs(out["hwy"])
        out["asphalt"] = up(self.asphalt, cv2.INTER_NEAREST, (a, b))
        out["sidewalk"] = up(self.sidewalk, cv2.INTER_NEAREST, (a, b))
        return out


def paint_roads(
    layout: Layout, mat: Materials, cidx: NDArray[np.uint16], stripe: NDArray[np.uint16], lum: F32
) -> F32:
    """Draw roads, sidewalks, paths and water cut-outs over ``cidx``; set ``lum`` to the
    paint/kerb brightness factor. Returns the road signed-distance field (m)."""
    sdf = np.empty(cidx.shape, np.float32)
    coarse = _Coarse(layout, mat)
    for a, b in strips(0, layout.frame.height):
        sdf[a:b] = _road_rows(layout, mat, coarse.rows(a, b), cidx[a:b], stripe[a:b], lum[a:b], a)
    return sdf


def _road_rows(
    layout: Layout,
    mat: Materials,
    f: dict[str, Raster],
    cidx: NDArray[np.uint16],
    stripe: NDArray[np.uint16],
    lum: F32,
    row0: int,
) -> F32:
    """Road layer for one strip of rows starting at pixel row ``row0``."""
    g = layout.frame.gsd
    u, v, su, sv, hw, sw = (
        np.asarray(f[k], np.float32) for k in ("u", "v", "su", "sv", "hw", "sw")
    )
    du, dv = _line_dist(u, su), _line_dist(v, sv)
    water = np.asarray(f["water"], np.float32)

    # Street grids end at the shore; arterials (district boundaries) and highway bridge it.
    grid = np.minimum(du, dv) - hw
    np.maximum(grid, water * np.float32(-50.0), out=grid)
    bnd = np.asarray(f["bnd"], np.float32)
    art_hw = np.asarray(f["art_hw"], np.float32)
    art = bnd - art_hw
    hwy_d = np.asarray(f["hwy"], np.float32)
    hwy = hwy_d - np.float32(layout.highway_hw)
    sdf: F32 = np.minimum(np.minimum(grid, art), hwy)

    # Grid paint: dashed centre lines (not inside junctions) and zebra crossings.
    dash_v = _frac(v * (sv / np.float32(9.0))) < 0.35
    dash_u = _frac(u * (su / np.float32(9.0))) < 0.35
    paint = np.maximum(
        coverage(du, _LINE_W, g) * ((dv > hw + 1.0) & dash_v),
        coverage(dv, _LINE_W, g) * ((du > hw + 1.0) & dash_u),
    )
    paint *= f["marked"]
    zebra = ((du < hw - 0.5) & (dv > hw + 1.0) & (dv < hw + 4.0) & (_frac(du) < 0.5)) | (
        (dv < hw - 0.5) & (du > hw + 1.0) & (du < hw + 4.0) & (_frac(dv) < 0.5)
    )
    np.maximum(paint, zebra * f["crosswalk"], out=paint)
    paint *= (art > 0) & (hwy > 0)

    # Arterial paint: double centre line and edge lines on urban arterials.
    art_paint = np.maximum(
        coverage(np.abs(bnd - np.float32(0.2)), 0.12, g),
        coverage(np.abs(bnd - (art_hw - np.float32(0.6))), _LINE_W, g),
    )
    np.copyto(paint, art_paint, where=(art < 0) & (art_hw >= 5.0) & (hwy > 0))

    surface = np.asarray(f["asphalt"], np.uint16)
    np.copyto(surface, np.uint16(mat.arterial), where=art < 0)
    sidewalk = (sdf >= 0) & (sdf < sw)
    curve = layout.highway_curve
    if curve is not None:
        ca, sa = math.cos(curve.angle), math.sin(curve.angle)
        px_x = ((np.arange(u.shape[1]) + 0.5) * g - curve.ox).astype(np.float32)
        px_y = ((np.arange(row0, row0 + u.shape[0]) + 0.5) * g - curve.oy).astype(np.float32)
        along = px_x[None, :] * np.float32(ca / 12.0) + px_y[:, None] * np.float32(sa / 12.0)
        lane = _line_dist(
            (hwy_d - np.float32(_MEDIAN)) / np.float32(_LANE_W), np.full_like(hwy_d, _LANE_W)
        )
        dashed = coverage(lane, _LINE_W, g) * (_frac(along) < 0.3) * (hwy < -1.5)
        solid = np.maximum(
            coverage(np.abs(hwy_d - np.float32(_MEDIAN)), _LINE_W, g),
            coverage(np.abs(hwy + np.float32(0.7)), _LINE_W, g),
        )
        np.copyto(paint, np.maximum(dashed, solid), where=hwy < 0)
        np.copyto(surface, np.uint16(mat.highway), where=hwy < 0)
        sidewalk |= hwy_d < _MEDIAN - 0.3

    road = sdf < 0
    path = (np.asarray(f["path"], np.float32) < 0) & ~road & ~sidewalk
    np.copyto(cidx, surface, where=road)
    np.copyto(cidx, np.asarray(f["sidewalk"], np.uint16), where=sidewalk)
    np.copyto(cidx, np.uint16(mat.path), where=path)
    np.copyto(cidx, np.uint16(0), where=(water < 0) & ~road & ~sidewalk)
    stripe[road | sidewalk | (water < 0)] = 0
    kerb = coverage(np.abs(sdf), 0.25, g) * (sw > 0)
    lum[:] = np.float32(1.0) + np.float32(0.35) * kerb + np.float32(1.9) * paint * road
    return sdf
