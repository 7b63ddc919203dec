"""The query epoch's sensor: colour transform, optics blur, noise and JPEG compression.

Each step is skipped at its neutral value (exposure, gamma, saturation 1; white balance, blur,
noise 0; JPEG quality 0), so a neutral sensor hands the rendered pixels through untouched.
"""

from __future__ import annotations

from statistics import NormalDist

import cv2
import numpy as np
from numpy.typing import NDArray

from ._fields import strips

__all__ = ["apply_sensor"]

_LUMA = np.array([0.299, 0.587, 0.114], np.float32)


def _colour(rgb: NDArray[np.uint8], exposure: float, wb: float, gamma: float, sat: float) -> None:
    """In place: out = exposure * channel gain * in^(1/gamma) (a table per channel), then
    saturation about luma (one 3x3 colour matrix)."""
    levels = (np.arange(256, dtype=np.float64) / 255.0) ** (1.0 / gamma) * 255.0 * exposure
    gains = np.array([1.0 + wb, 1.0, 1.0 - wb])
    table = np.clip(np.round(levels[:, None] * gains[None, :]), 0, 255).astype(np.uint8)
    matrix = (sat * np.eye(3) + (1.0 - sat) * np.ones((3, 1)) * _LUMA[None, :]).astype(np.float32)
    for a, b in strips(0, rgb.shape[0]):
        rows = np.asarray(cv2.LUT(rgb[a:b], table[None]))
        rgb[a:b] = rows if sat == 1.0 else np.asarray(cv2.transform(rows, matrix))


def _gaussian_table(sigma: float) -> NDArray[np.int16]:
    """N(0, sigma^2) at the 256 byte quantiles, in whole grey levels: a uniformly drawn byte
    indexes a (quantised) Gaussian sample, 30x cheaper than drawing normals per pixel."""
    unit = NormalDist()
    z = np.array([unit.inv_cdf((k + 0.5) / 256.0) for k in range(256)])
    return np.round(z * sigma).astype(np.int16)


def apply_sensor(
    rgb: NDArray[np.uint8], params: dict[str, float], rng: np.random.Generator
) -> NDArray[np.uint8]:
    """The image a sensor with ``params`` records of the rendered ``rgb`` (a new array, or
    ``rgb`` itself when every step is neutral)."""
    exposure, wb = params["exposure"], params["white_balance"]
    gamma, sat = params["gamma"], params["saturation"]
    out = rgb
    if (exposure, wb, gamma, sat) != (1.0, 0.0, 1.0, 1.0):
        out = out.copy()
        _colour(out, exposure, wb, gamma, sat)
    if params["blur_px"] > 0:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), params["blur_px"]))
    if params["noise"] > 0:
        out = out.copy() if out is rgb else out
        table = _gaussian_table(params["noise"])
        for a, b in strips(0, out.shape[0]):
            rows = out[a:b]
            draws = np.frombuffer(rng.bytes(rows.size), np.uint8).reshape(rows.shape)
            noisy = rows.astype(np.int16) + table[draws]
            out[a:b] = np.clip(noisy, 0, 255).astype(np.uint8)
    quality = int(params["jpeg_quality"])
    if quality > 0:
        bgr = np.ascontiguousarray(out[..., ::-1])
        ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR image
            raise RuntimeError("JPEG encoding failed")
        decoded = np.asarray(cv2.imdecode(data, cv2.IMREAD_COLOR), np.uint8)
        out = np.ascontiguousarray(decoded[..., ::-1])
    return out
