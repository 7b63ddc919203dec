"""Raster geometry and smooth random fields shared by the synthetic-city layers.

Layout decisions live on a coarse metre grid (``Frame.cell`` metres per cell) that does not
depend on the ground sample distance, so the same seed and metre extent give the same city
at any gsd; only pixel-level texture noise is drawn per pixel.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
Raster = NDArray[Any]  # any numeric dtype accepted by OpenCV

# 1 / std of unit white noise after bicubic (a = -0.75) interpolation, measured once.
_CUBIC_GAIN = 1.1644
_MIN_CELL_M = 2.0
_MAX_COARSE = 1024
STRIP = 128  # rows per strip for full-resolution passes (keeps temporaries in cache)


def strips(start: int, stop: int, reverse: bool = False) -> Iterator[tuple[int, int]]:
    """Row ranges [a, b) of at most ``STRIP`` rows covering [start, stop)."""
    bounds = [(a, min(a + STRIP, stop)) for a in range(start, stop, STRIP)]
    return iter(bounds[::-1] if reverse else bounds)


@dataclass(frozen=True)
class LocalFrame:
    """A rotated frame in image metres: origin (ox, oy), first axis at ``angle`` radians."""

    ox: float
    oy: float
    angle: float

    def xy(self, s: float, t: float) -> tuple[float, float]:
        """Image metres of local coordinates (s along the first axis, t across it)."""
        c, n = math.cos(self.angle), math.sin(self.angle)
        return self.ox + s * c - t * n, self.oy + s * n + t * c

    def frame_coords(self, x: F32, y: F32) -> tuple[F32, F32]:
        """Along (a) and across (b) local coordinates of metre points, in float32."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        dx, dy = x - np.float32(self.ox), y - np.float32(self.oy)
        return dx * np.float32(c) + dy * np.float32(s), dy * np.float32(c) - dx * np.float32(s)


@dataclass(frozen=True)
class Frame:
    """Pixel grid of the output plus the coarse metre grid the layout fields live on."""

    width: int
    height: int
    gsd: float
    cell: float

    @classmethod
    def create(cls, width: int, height: int, gsd: float) -> Frame:
        """Pick a coarse cell of at least 2 m that keeps the coarse grid <= 1024 cells wide."""
        extent = max(width, height) * gsd
        return cls(width, height, gsd, max(_MIN_CELL_M, extent / _MAX_COARSE))

    @property
    def width_m(self) -> float:
        """Image width in metres."""
        return self.width * self.gsd

    @property
    def height_m(self) -> float:
        """Image height in metres."""
        return self.height * self.gsd

    @property
    def coarse_shape(self) -> tuple[int, int]:
        """(rows, cols) of the coarse grid; at least 2x2 so bilinear lookups are defined."""
        rows = max(2, math.ceil(self.height_m / self.cell))
        cols = max(2, math.ceil(self.width_m / self.cell))
        return rows, cols

    def coarse_xy(self) -> tuple[F32, F32]:
        """Metre coordinates of coarse cell centres as (x of each column, y of each row)."""
        rows, cols = self.coarse_shape
        xs = ((np.arange(cols) + 0.5) * self.cell).astype(np.float32)
        ys = ((np.arange(rows) + 0.5) * self.cell).astype(np.float32)
        return xs, ys

    def to_px(self, pts_m: F64) -> F64:
        """Convert metre coordinates to (sub)pixel coordinates (pixel centres at +0.5 px)."""
        return pts_m / self.gsd - 0.5

    def upsample(
        self,
        field: Raster,
        interp: int = cv2.INTER_LINEAR,
        rows: tuple[int, int] | None = None,
        shift: tuple[float, float] = (0.0, 0.0),
    ) -> Raster:
        """Resample a coarse field to full resolution (optionally only pixel rows [a, b)).

        ``shift`` offsets the sampling position in coarse cells; with nearest-neighbour
        sampling, shifts of +-0.5 pick each of the four cells around a pixel.
        """
        a, b = (0, self.height) if rows is None else rows
        k = self.gsd / self.cell
        off = 0.5 * k - 0.5
        mat = np.array([[k, 0.0, off + shift[0]], [0.0, k, off + k * a + shift[1]]])
        out = cv2.warpAffine(
            field,
            mat,
            (self.width, b - a),
            flags=interp | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return np.asarray(out)

    def sample(self, field: F32, x: F64, y: F64) -> F64:
        """Bilinear lookup of a coarse field at metre coordinates (clamped at the border)."""
        rows, cols = field.shape[:2]
        fx = np.clip(x / self.cell - 0.5, 0.0, cols - 1.001)
        fy = np.clip(y / self.cell - 0.5, 0.0, rows - 1.001)
        ix = fx.astype(np.intp)
        iy = fy.astype(np.intp)
        tx = fx - ix
        ty = fy - iy
        top = field[iy, ix] * (1.0 - tx) + field[iy, ix + 1] * tx
        bottom = field[iy + 1, ix] * (1.0 - tx) + field[iy + 1, ix + 1] * tx
        return np.asarray(top * (1.0 - ty) + bottom * ty, dtype=np.float64)

    def sample_nearest(self, field: Raster, x: F64, y: F64) -> Raster:
        """Nearest-cell lookup of a coarse (label) field at metre coordinates."""
        rows, cols = field.shape[:2]
        ix = np.clip((x / self.cell).astype(np.intp), 0, cols - 1)
        iy = np.clip((y / self.cell).astype(np.intp), 0, rows - 1)
        return field[iy, ix]


def smooth_noise(rng: np.random.Generator, frame: Frame, scale_m: float) -> F32:
    """Unit-std bicubic value noise on the coarse grid with features of ``scale_m`` metres."""
    rows, cols = frame.coarse_shape
    gw = math.ceil(cols * frame.cell / scale_m) + 4
    gh = math.ceil(rows * frame.cell / scale_m) + 4
    grid = rng.standard_normal((gh, gw)).astype(np.float32)
    k = frame.cell / scale_m
    off = 0.5 * k + 1.5
    mat = np.array([[k, 0.0, off], [0.0, k, off]])
    out = cv2.warpAffine(
        grid,
        mat,
        (cols, rows),
        flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REFLECT101,
    )
    return np.asarray(out) * np.float32(_CUBIC_GAIN)


def fbm(rng: np.random.Generator, frame: Frame, scale_m: float, octaves: int = 3) -> F32:
    """Fractal sum of ``smooth_noise`` octaves (halving scale), renormalised to unit std."""
    total = np.zeros(frame.coarse_shape, np.float32)
    norm = 0.0
    for k in range(octaves):
        amp = 0.5**k
        scale = max(scale_m * amp, 2.0 * frame.cell)
        total += np.float32(amp) * smooth_noise(rng, frame, scale)
        norm += amp * amp
    return total / np.float32(math.sqrt(norm))


class PixelNoise:
    """Unit-std noise with feature size ~``sigma_px`` pixels, produced strip by strip.

    Features of several pixels are drawn once on a reduced grid and upsampled bicubically
    per strip; pixel-scale grain (sigma < 2) is drawn per strip directly.
    """

    def __init__(self, rng: np.random.Generator, frame: Frame, sigma_px: float) -> None:
        self.rng = rng
        self.width = frame.width
        self.step = max(1, int(sigma_px))
        self.blur = sigma_px / self.step
        self.grid: F32 | None = None
        self.amount = 0.0
        if self.step > 1:
            grid = rng.random(
                (frame.height // self.step + 3, frame.width // self.step + 3), dtype=np.float32
            )
            self.grid = _normalised(grid, self.blur)

    def remixed(self, amount: float) -> PixelNoise:
        """This noise mixed with its own 180-degree-rotated copy (:func:`remix`): another
        epoch's texture of the same statistics, at no extra draws."""
        self.amount = amount
        if self.grid is not None:
            self.grid = remix(self.grid, amount)
        return self

    def rows(self, a: int, b: int) -> F32:
        """Noise for pixel rows [a, b) (call in increasing row order for determinism)."""
        if self.grid is None:
            values = _normalised(self.rng.random((b - a, self.width), dtype=np.float32), self.blur)
            return remix(values, self.amount) if self.amount > 0 else values
        k = 1.0 / self.step
        mat = np.array([[k, 0.0, 0.5 * k - 0.5], [0.0, k, (a + 0.5) * k - 0.5]])
        out = cv2.warpAffine(
            self.grid,
            mat,
            (self.width, b - a),
            flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT101,
        )
        return np.asarray(out)


def remix(values: F32, amount: float) -> F32:
    """Unit noise re-drawn by ``amount`` in [0, 1] without new draws: cos * values + sin *
    values rotated by 180 degrees (angle amount * 90 degrees), independent of ``values`` at
    1 except about the centre, with the same variance throughout."""
    angle = 0.5 * math.pi * amount
    return np.asarray(
        np.float32(math.cos(angle)) * values + np.float32(math.sin(angle)) * values[::-1, ::-1],
        np.float32,
    )


def _normalised(values: F32, blur: float) -> F32:
    """Optionally blur, then shift/scale to zero mean and unit std."""
    if blur > 0.3:
        values = np.asarray(cv2.GaussianBlur(values, (0, 0), blur))
    values -= np.float32(values.mean())
    values *= np.float32(1.0 / (float(values.std()) + 1e-6))
    return values


def coverage(dist: F32, width: float | F32, gsd: float) -> F32:
    """Anti-aliased coverage of a line of ``width`` metres given distance to its axis (m)."""
    cov = (np.float32(0.5) * width - dist) * np.float32(1.0 / gsd) + np.float32(0.5)
    return np.clip(cov, 0.0, 1.0, out=cov)
