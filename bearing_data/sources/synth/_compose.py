"""Rendering driver: vector layers, then strip-wise pixel passes into RGB + DSM.

Full-resolution passes (roads, textures, canopy shading, shadows, colour) run over strips
of rows so temporaries stay small and cache-resident; blurs that cross strip borders are
computed with a halo of context rows. Colour is resolved once per strip from the palette
index raster, multiplied by texture noise, object shading and sky-lit cast shadows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from ._fields import F32, F64, Frame, PixelNoise, coverage, fbm, remix, strips
from ._layout import Layout, Use
from ._palette import GROUND, SHORE, WATER_DEEP, WATER_SHALLOW
from ._placement import Scene
from ._raster import (
    Rasters,
    draw_boats,
    draw_boxes,
    draw_cars,
    draw_parcels,
    draw_trees,
    sun_vector,
)
from ._roads import paint_roads
from ._season import seasonal

_SHADOW_RGB = (0.40, 0.44, 0.50)  # shadowed / lit ratio per channel (sky-lit shadows)
_CORRUGATION_AMP = 0.12
_SHADOW_HALO = 4


@dataclass(frozen=True)
class Look:
    """What a query epoch renders beyond its scene: the season of the ground covers (0 = the
    reference's), how much of the surface texture is re-drawn (0 = the reference's noise, 1 =
    another draw of it: wear, growth, ploughing), and boats on the water (rows like
    ``Scene.cars``). The default is the reference epoch, drawn with exactly its operations."""

    season: float = 0.0
    texture: float = 0.0
    boats: F64 = field(default_factory=lambda: np.zeros((0, 6)))


def _ground(rng: np.random.Generator, layout: Layout, look: Look) -> tuple[F32, F32]:
    """Coarse ground colour (land-use covers, soft water and shore) and texture amplitude."""
    season = look.season
    fr = layout.frame
    use = layout.districts.use[layout.label]
    table_a = np.array([GROUND[u][0] for u in Use], np.float32)
    table_b = np.array([GROUND[u][1] for u in Use], np.float32)
    if season > 0:
        table_a, table_b = seasonal(table_a, season), seasonal(table_b, season)
    cover_a, cover_b = table_a[use], table_b[use]
    mix_noise, bright_noise = fbm(rng, fr, 40.0), fbm(rng, fr, 12.0)
    if look.texture > 0:
        mix_noise, bright_noise = remix(mix_noise, look.texture), remix(bright_noise, look.texture)
    mix = np.clip(0.5 + 0.6 * mix_noise, 0.0, 1.0)[..., None]
    bright = (1.0 + 0.07 * bright_noise)[..., None]
    col = (cover_a * (1.0 - mix) + cover_b * mix) * bright
    w = layout.water[..., None]
    shore = np.clip(1.0 - np.abs(w - 1.2) / 1.8, 0.0, 1.0) * 0.8
    col = col * (1.0 - shore) + np.array(SHORE, np.float32) * shore
    depth = np.clip(-w / 10.0, 0.0, 1.0)
    water = np.array(WATER_SHALLOW, np.float32) * (1 - depth) + np.array(WATER_DEEP) * depth
    alpha = np.clip(0.5 - w / 1.5, 0.0, 1.0)
    col = col * (1.0 - alpha) + water * alpha
    tex = 0.11 * (1.0 - alpha[..., 0]) + 0.025 * alpha[..., 0]
    return np.ascontiguousarray(col, np.float32), tex.astype(np.float32)


def _apply_stripes(frame: Frame, stripe: NDArray[np.uint16], table: F64, lum: F32) -> None:
    """Row texture / painted lines per object: table rows are (angle, period, amp, line w)."""
    ang, period, amp, line = table.T
    period = np.maximum(period, 1e-3)  # rows of objects without stripes are never indexed
    rows_ok = np.clip((period / frame.gsd - 2.0) / 2.0, 0.0, 1.0)  # fade rows below Nyquist
    amp_eff = np.where(line > 0, amp, amp * rows_ok).astype(np.float32)
    kx = (np.cos(ang) / period).astype(np.float32)
    ky = (np.sin(ang) / period).astype(np.float32)
    period32, line32 = period.astype(np.float32), line.astype(np.float32)
    g = np.float32(frame.gsd)
    for a, b in strips(0, frame.height):
        flat = stripe[a:b].ravel()
        idx = np.flatnonzero(flat)
        if not len(idx):
            continue
        sid = flat[idx].astype(np.intp) - 1
        x = ((idx % frame.width).astype(np.float32) + np.float32(0.5)) * g
        y = ((idx // frame.width + a).astype(np.float32) + np.float32(0.5)) * g
        t = x * kx[sid] + y * ky[sid]
        t -= np.floor(t)
        t -= np.float32(0.5)
        np.abs(t, out=t)  # 0.5 on the stripe lines, 0 half-way between them
        rows = np.float32(1.0) - np.float32(4.0) * t
        width = line32[sid]
        painted = coverage((np.float32(0.5) - t) * period32[sid], width, frame.gsd)
        pattern = np.where(width > 0, painted, rows)
        lum_rows = lum[a:b].ravel()
        lum_rows[idx] *= np.float32(1.0) + amp_eff[sid] * pattern


def _shade_canopy(
    layout: Layout, canopy: F32, colours: NDArray[np.uint16], r: Rasters, leaf: PixelNoise
) -> None:
    """Where crowns top the DSM: tree colour and dome hill-shading with leaf-clump noise."""
    fr = layout.frame
    dsm, cidx, lum = r.dsm, r.cidx, r.lum
    sigma = 1.0 / fr.gsd
    halo = math.ceil(3 * sigma) + 2
    lx, ly, lz = (np.float32(v) for v in sun_vector(layout))
    k = np.float32(1.0 / (8.0 * fr.gsd))
    for a, b in strips(0, fr.height):
        noise = leaf.rows(a, b)
        top = canopy[a:b] > dsm[a:b]
        if not top.any():
            continue
        a0, b0 = max(0, a - halo), min(fr.height, b + halo)
        surf = np.asarray(cv2.GaussianBlur(canopy[a0:b0], (0, 0), sigma))
        gx = np.asarray(cv2.Sobel(surf, cv2.CV_32F, 1, 0, ksize=3))[a - a0 : b - a0] * k
        gy = np.asarray(cv2.Sobel(surf, cv2.CV_32F, 0, 1, ksize=3))[a - a0 : b - a0] * k
        lambert = (lz - gx * lx - gy * ly) / (np.sqrt(1.0 + gx * gx + gy * gy) * lz)
        shade = np.clip(0.55 + 0.45 * lambert, 0.35, 1.5) * (1.0 + 0.22 * noise)
        np.copyto(cidx[a:b], colours[a:b], where=top)
        np.copyto(lum[a:b], shade, where=top)


def _shadow_reach(solid: F32, layout: Layout) -> F32:
    """Highest sun-ray obstruction per pixel: max over t of solid(p + t*sun) - t*drop.

    Log-step max-plus propagation: after step k the offsets t < 2^k are covered, so only
    ~log2(longest shadow in px) shifted passes run. Each pass is done in place, strip by
    strip in the order that reads source rows before they are updated.
    """
    h, w = solid.shape
    lx, ly, lz = sun_vector(layout)
    major = max(abs(lx), abs(ly))
    dx, dy = lx / major, ly / major
    drop = layout.frame.gsd * math.hypot(dx, dy) * lz / math.hypot(lx, ly)
    reach = solid.copy()
    top = float(solid.max())
    if top <= 0:
        return reach
    for k in range(math.ceil(math.log2(top / drop + 1.0))):
        n = 1 << k
        ox, oy = round(n * dx), round(n * dy)
        if abs(ox) >= w or abs(oy) >= h:
            break
        c = np.float32(n * drop)
        x0, x1 = max(0, -ox), w - max(0, ox)
        for a, b in strips(max(0, -oy), h - max(0, oy), reverse=oy < 0):
            dst = reach[a:b, x0:x1]
            np.maximum(dst, reach[a + oy : b + oy, x0 + ox : x1 + ox] - c, out=dst)
    return reach


def render(
    rng: np.random.Generator, layout: Layout, scene: Scene, look: Look | None = None
) -> tuple[NDArray[np.uint8], F32]:
    """Draw everything; returns (rgb uint8 (H, W, 3), dsm float32 (H, W)).

    The draws of ``rng`` never depend on the scene or the look, so two epochs of one city
    share their textures wherever their objects agree.
    """
    look = Look() if look is None else look
    fr = layout.frame
    shape = (fr.height, fr.width)
    r = Rasters.create(fr)
    cidx, lum, dsm = r.cidx, r.lum, r.dsm
    stripe = np.zeros(shape, np.uint16)
    draw_parcels(fr, scene, cidx, stripe)
    sdf = paint_roads(layout, scene.materials, cidx, stripe, lum)
    box_stripes = draw_boxes(layout, scene, r, stripe, len(scene.parcels))
    draw_cars(layout, scene, sdf, r, stripe)
    if len(look.boats):
        draw_boats(layout, look.boats, r)
    table = np.concatenate(
        [
            scene.parcel_attr[:, 1:5],
            np.array([[a, p, _CORRUGATION_AMP, 0.0] for a, p in box_stripes]).reshape(-1, 4),
        ]
    )
    _apply_stripes(fr, stripe, table, lum)
    del stripe
    canopy, colours, crowns = draw_trees(layout, scene, sdf, dsm)
    del sdf
    leaf = PixelNoise(rng, fr, 0.5 / fr.gsd)
    _shade_canopy(layout, canopy, colours, r, leaf.remixed(look.texture) if look.texture else leaf)
    del colours
    reach = _shadow_reach(dsm, layout)
    np.maximum(reach, crowns, out=reach)
    del crowns

    ground, ground_tex = _ground(rng, layout, look)
    pal_rgb, pal_tex = scene.palette.arrays()
    grain = PixelNoise(rng, fr, 0.6)
    clumps = PixelNoise(rng, fr, 0.6 / fr.gsd)
    patches = PixelNoise(rng, fr, 5.0 / fr.gsd)
    if look.texture > 0:
        grain, clumps, patches = (n.remixed(look.texture) for n in (grain, clumps, patches))
    gain = (rng.uniform(0.92, 1.08) * (1.0 + rng.uniform(-0.04, 0.04, 3))).astype(np.float32)
    haze = np.float32(rng.uniform(0.0, 12.0))
    out = np.empty((*shape, 3), np.uint8)
    for a, b in strips(0, fr.height):
        a0, b0 = max(0, a - _SHADOW_HALO), min(fr.height, b + _SHADOW_HALO)
        surface = np.maximum(dsm[a0:b0], canopy[a0:b0])
        shaded = (reach[a0:b0] > surface + np.float32(0.3)).astype(np.float32)
        shadow = np.asarray(cv2.GaussianBlur(shaded, (0, 0), 0.6))[a - a0 : b - a0]
        canopy[a:b] = surface[a - a0 : b - a0]  # canopy becomes the output DSM

        c = cidx[a:b]
        is_ground = c == 0
        rgb = pal_rgb[c]
        np.copyto(rgb, fr.upsample(ground, rows=(a, b)), where=is_ground[..., None])
        tex = pal_tex[c]
        np.copyto(tex, fr.upsample(ground_tex, rows=(a, b)), where=is_ground)
        factor = np.float32(1.0) + tex * (
            np.float32(0.6) * grain.rows(a, b) + np.float32(0.8) * clumps.rows(a, b)
        )
        factor += np.float32(0.05) * patches.rows(a, b)
        factor *= lum[a:b]
        for ch in range(3):
            keep = np.float32(1.0 - _SHADOW_RGB[ch])
            rgb[..., ch] *= factor * (np.float32(1.0) - shadow * keep) * gain[ch]
        rgb += haze
        out[a:b] = cv2.convertScaleAbs(rgb)
    return np.asarray(cv2.GaussianBlur(out, (0, 0), 0.45)), canopy
