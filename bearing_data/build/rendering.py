"""Rendering of satellite-view patches: a rotated crop that warps only the patch's pixels.

The reference code rotates the whole city image for every sample and truncates the centre to
whole pixels; here one ``cv2.warpAffine`` samples the 256x256 output directly from the city at
the sub-pixel centre, so the cost is independent of the city size.

A rotated patch walks the city's rows diagonally, one cache line per output pixel, which the
memory prefetcher cannot follow; so a block's patches are warped from one contiguous copy of
the part of the city they read (:func:`footprints_window`, :func:`block_source`), small enough
to stay in the core's cache for all of them.
"""

from __future__ import annotations

import math
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.geometry import Window, intersection_area, patch_affine, patch_corners

__all__ = [
    "block_source",
    "block_warps",
    "extract_patch",
    "footprint_fraction_invalid",
    "footprints_window",
    "outside_fraction",
    "outside_fractions",
    "warp_patch",
]

_BORDERS = {"constant": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT_101}


def extract_patch(
    image: NDArray[np.uint8],
    u: float,
    v: float,
    heading_deg: float,
    size: int,
    *,
    border: Literal["constant", "reflect"] = "constant",
    interpolation: int = cv2.INTER_LINEAR,
) -> NDArray[np.uint8]:
    """The ``size`` x ``size`` patch centred on (u, v) whose "up" points along the heading.

    Equivalent to rotating the map clockwise by theta = (360 - heading) % 360 about (u, v) and
    cropping the axis-aligned window centred there. Bilinear by default; pixels outside the
    image are black (``constant``) or mirrored (``reflect``).
    """
    m = patch_affine(u, v, size, heading_deg)
    return warp_patch(image, m, size, border=border, interpolation=interpolation)


def warp_patch(
    image: NDArray[np.uint8],
    affine: NDArray[np.float64],
    size: int,
    *,
    border: Literal["constant", "reflect"] = "constant",
    interpolation: int = cv2.INTER_LINEAR,
) -> NDArray[np.uint8]:
    """:func:`extract_patch` from the pose's :func:`~bearing_data.geometry.patch_affine`
    matrix (computed for many poses at once by a caller that has them)."""
    out = cv2.warpAffine(
        image,
        affine,
        (size, size),
        flags=interpolation | cv2.WARP_INVERSE_MAP,
        borderMode=_BORDERS[border],
        borderValue=0,
    )
    return np.asarray(out, dtype=np.uint8)


def block_source(crop: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The contiguous copy of a BGR crop (:func:`footprints_window`) that a block's patches
    are warped from, as BGRA: OpenCV's bilinear warp of four channels is faster than of three
    and gives the same three (``benchmarks/warp_channels.py``: about 2x under ``reflect``,
    and 190-198 against 231-240 us a 256 px patch under ``constant``). The fourth channel is
    padding, which :func:`~bearing_data.io.codecs.encode_image` does not encode."""
    if crop.ndim == 3 and crop.shape[2] == 3:
        return np.asarray(cv2.cvtColor(crop, cv2.COLOR_BGR2BGRA), dtype=np.uint8)
    return np.ascontiguousarray(crop)


def block_warps(
    image: NDArray[np.uint8],
    corners: NDArray[np.float64],
    us: NDArray[np.float64],
    vs: NDArray[np.float64],
    headings: NDArray[np.float64],
    size: int,
) -> tuple[NDArray[np.uint8], NDArray[np.float64], Window | None]:
    """What a block's patches (poses ``us``, ``vs``, ``headings``; footprint ``corners``) are
    warped from and with: the :func:`block_source` of the part of ``image`` they read, each
    pose's warp matrix into it, and that part (None: the whole image, for footprints that
    reach past it, where the border mode must see the image's own edges)."""
    box = footprints_window(corners, Window(0, 0, image.shape[1], image.shape[0]))
    if box is None:
        return image, patch_affine(us, vs, size, headings), None
    ox, oy = int(box.col_off), int(box.row_off)
    return block_source(image[box.slices()]), patch_affine(us - ox, vs - oy, size, headings), box


def footprints_window(corners: NDArray[np.float64], image: Window) -> Window | None:
    """The whole-pixel window holding every pixel that warping these footprints (N, 4, 2
    corners, continuous coordinates) reads, or None when it reaches past the image, where
    the border mode must see the image's real edges."""
    # bilinear reads the pixels either side of x - 0.5; two more absorb OpenCV's rounding
    x0, y0 = math.floor(corners[..., 0].min()) - 2, math.floor(corners[..., 1].min()) - 2
    x1, y1 = math.ceil(corners[..., 0].max()) + 2, math.ceil(corners[..., 1].max()) + 2
    ix0, iy0, ix1, iy1 = image.bounds
    if x0 < ix0 or y0 < iy0 or x1 > ix1 or y1 > iy1:
        return None
    return Window(x0, y0, x1 - x0, y1 - y0)


def footprint_fraction_invalid(
    valid: NDArray[np.bool_], u: float, v: float, heading_deg: float, size: int
) -> float:
    """Share of a patch footprint's in-image part that falls on nodata pixels."""
    invalid = (~valid).view(np.uint8)
    sampled = extract_patch(invalid, u, v, heading_deg, size, interpolation=cv2.INTER_NEAREST)
    h, w = valid.shape
    inside = intersection_area(patch_corners(u, v, size, heading_deg), Window(0, 0, w, h))
    return min(float(sampled.sum()) / inside, 1.0) if inside > 0 else 0.0


def outside_fraction(corners: NDArray[np.float64], image: Window, area: float) -> float:
    """Share of a footprint (corners, own area) outside the image window (filled by the border)."""
    return outside_fractions(corners[None], image, area)[0]


def outside_fractions(corners: NDArray[np.float64], image: Window, area: float) -> list[float]:
    """:func:`outside_fraction` of N footprints (N, V, 2) of equal ``area``; the footprints
    wholly inside are found at once, the others clipped one by one."""
    x0, y0, x1, y1 = image.bounds
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    inside = ((lo[:, 0] >= x0) & (lo[:, 1] >= y0) & (hi[:, 0] <= x1) & (hi[:, 1] <= y1)).tolist()
    return [
        0.0  # exact; the polygon clip below works in float32
        if ok
        else max(0.0, 1.0 - intersection_area(c, image) / area)
        for ok, c in zip(inside, corners, strict=True)
    ]
