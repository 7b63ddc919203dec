"""The query epoch's sensor: colour transform, optics blur, noise and JPEG compression.

Each step is skipped at its neutral value (exposure, gamma, saturation 1; white balance, blur,
noise 0; JPEG quality 0), so a neutral sensor hands the rendered pixels through untouched.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from ._fields import strips

__all__ = ["apply_sensor"]

_LUMA = np.array([0.299, 0.587, 0.114], np.float32)


def _colour(rgb: NDArray[np.uint8], exposure: float, wb: float, gamma: float, sat: float) -> None:
    """In place: out = exposure * channel gain * in^(1/gamma), then saturation about luma."""
    levels = (np.arange(256, dtype=np.float64) / 255.0) ** (1.0 / gamma)
    gains = exposure * np.array([1.0 + wb, 1.0, 1.0 - wb])
    tables = (levels[None, :] * gains[:, None]).astype(np.float32)  # (3, 256), 0..1+ scale
    for a, b in strips(0, rgb.shape[0]):
        rows = rgb[a:b]
        x = np.stack([tables[c][rows[..., c]] for c in range(3)], axis=-1)
        if sat != 1.0:
            grey = (x @ _LUMA)[..., None]
            x = grey + np.float32(sat) * (x - grey)
        rgb[a:b] = np.clip(x * np.float32(255.0) + np.float32(0.5), 0.0, 255.0).astype(np.uint8)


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
        sigma = np.float32(params["noise"])
        for a, b in strips(0, out.shape[0]):
            grain = rng.standard_normal(out[a:b].shape, dtype=np.float32) * sigma
            out[a:b] = np.clip(out[a:b] + grain + np.float32(0.5), 0.0, 255.0).astype(np.uint8)
    quality = int(params["jpeg_quality"])
    if quality > 0:
        bgr = np.ascontiguousarray(out[..., ::-1])
        ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR image
            raise RuntimeError("JPEG encoding failed")
        decoded = np.asarray(cv2.imdecode(data, cv2.IMREAD_COLOR), np.uint8)
        out = np.ascontiguousarray(decoded[..., ::-1])
    return out
