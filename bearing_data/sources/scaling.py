"""Scaling non-8-bit sources (16-bit reflectance, float32) to 8-bit RGB.

The mapping is found once per source (every file of a mosaic together) from a decimated read of
the whole source, which GDAL serves from overviews when there are any, so every city cut from
one source gets the same mapping; it is measured once per process for a source (its files'
paths, sizes and modification times), the bands and the scale, not again for each city. Each
band gets its own ``[lo, hi]``; values map linearly to 0..255, clipped, rounded to nearest.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
import rasterio
from numpy.typing import NDArray
from rasterio.errors import RasterioError

from bearing_data.errors import ImageReadError, ParameterError

__all__ = ["Scale", "band_ranges", "to_uint8"]

#: Longest side of the decimated read the percentiles and min/max come from.
SAMPLE_SIDE = 1024
Ranges = list[tuple[float, float]]


@dataclass(frozen=True)
class Scale:
    """``percentile`` (``low``/``high`` in %), ``minmax``, or ``fixed`` (``min``/``max``)."""

    method: Literal["percentile", "minmax", "fixed"]
    low: float = 2.0
    high: float = 98.0
    min: float | None = None
    max: float | None = None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scale:
        """A scale from the recipe's ``scale:`` mapping (schema-checked), refusing empty ones."""
        scale = cls(**data)
        if scale.method == "fixed":
            if scale.min is None or scale.max is None or not scale.min < scale.max:
                raise ParameterError(
                    f"scale {{method: fixed, min: {scale.min}, max: {scale.max}}} needs min < max",
                    "give scale.min below scale.max (source values that map to 0 and 255)",
                )
        elif scale.method == "percentile" and not scale.low < scale.high:
            raise ParameterError(
                f"scale percentiles low {scale.low} >= high {scale.high}",
                "give scale.low below scale.high, e.g. low: 2, high: 98",
            )
        return scale

    def to_recipe(self) -> dict[str, Any]:
        """The recipe's ``scale:`` mapping of this scale."""
        if self.method == "percentile":
            return {"method": self.method, "low": self.low, "high": self.high}
        if self.method == "fixed":
            return {"method": self.method, "min": self.min, "max": self.max}
        return {"method": self.method}

    def to_record(self, ranges: Ranges | None) -> dict[str, Any]:
        rec: dict[str, Any] = {"method": self.method}
        if self.method == "percentile":
            rec.update(low=self.low, high=self.high)
        rec["ranges"] = [list(r) for r in ranges or []]
        return rec


def _sample(path: Path, bands: tuple[int, ...]) -> NDArray[np.float64]:
    """A decimated read of the whole file: (bands, N) valid values."""
    try:
        with rasterio.open(path) as ds:
            k = max(1.0, max(ds.width, ds.height) / SAMPLE_SIDE)
            shape = (len(bands), max(1, round(ds.height / k)), max(1, round(ds.width / k)))
            data = ds.read(list(bands), out_shape=shape, masked=True)
    except RasterioError as exc:
        raise ImageReadError(path, str(exc).splitlines()[0]) from exc
    values = np.ma.filled(data.astype(np.float64), np.nan).reshape(len(bands), -1)
    return values[:, np.isfinite(values).all(axis=0)]


def band_ranges(paths: tuple[Path, ...], bands: tuple[int, ...], scale: Scale) -> Ranges:
    """``[lo, hi]`` per band for the whole source (all files), refusing a constant source."""
    if scale.method == "fixed":
        assert scale.min is not None
        assert scale.max is not None
        return [(scale.min, scale.max)] * len(bands)
    files = tuple((p, p.stat().st_size, p.stat().st_mtime_ns) for p in paths)
    return list(_measured(files, tuple(bands), scale))


@lru_cache(maxsize=64)
def _measured(
    files: tuple[tuple[Path, int, int], ...], bands: tuple[int, ...], scale: Scale
) -> tuple[tuple[float, float], ...]:
    """The ranges of a source, keyed by its files' (path, size, mtime_ns): every city of one
    source reuses them (errors are not cached)."""
    paths = tuple(f[0] for f in files)
    values = np.concatenate([_sample(p, bands) for p in paths], axis=1)
    if values.shape[1] == 0:
        raise ImageReadError(paths[0], "no valid pixels to scale from", "check its nodata value")
    if scale.method == "minmax":
        lo, hi = values.min(axis=1), values.max(axis=1)
    else:
        lo, hi = np.percentile(values, [scale.low, scale.high], axis=1)
    ranges = tuple((float(a), float(b)) for a, b in zip(lo, hi, strict=True))
    flat = next((i for i, (a, b) in enumerate(ranges) if not a < b), None)
    if flat is not None:
        raise ParameterError(
            f"scale {scale.method}: band {bands[flat]} of '{paths[0].name}' gives min >= max "
            f"({ranges[flat][0]:g})",
            "give scale: {method: fixed, min: ..., max: ...}",
        )
    return ranges


def to_uint8(data: NDArray[Any], ranges: Ranges) -> NDArray[np.uint8]:
    """(bands, H, W) values mapped linearly from each band's ``[lo, hi]`` onto 0..255."""
    out = np.empty(data.shape, np.uint8)
    for i, (lo, hi) in enumerate(ranges):
        v = (data[i].astype(np.float32) - np.float32(lo)) * np.float32(255.0 / (hi - lo))
        out[i] = np.clip(np.nan_to_num(v) + 0.5, 0, 255).astype(np.uint8)
    return out
