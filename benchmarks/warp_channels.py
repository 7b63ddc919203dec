"""The satellite-view patch warp of a block's crop with three channels against four, under
each border mode, and the reflect-border sample step before and after ``block_source``.

Usage (from the repository root, ``PYTHONPATH=$PWD``)::

    python benchmarks/warp_channels.py                            # a synthetic 4096 px city
    python benchmarks/warp_channels.py --city /tmp/b90k/cities/34bc/rsi.tif --rounds 12

One thread (OpenCV's own threads off). An 880 px crop of the city and 100 random poses inside
it; per round, each way warps (or warps and encodes) all 100 patches, the ways alternating.
Printed: CPU microseconds per patch (the fastest round and the median) and whether the ways
give the same pixels (warps) or the same JPEG bytes (sample steps).

* ``warp``: ``cv2.warpAffine`` of the BGR crop and of its BGRA copy, bilinear, ``constant``
  and ``reflect`` borders;
* ``step``: the reflect-border sample step as it was (the BGR crop: warp, q95 JPEG encode)
  and as it is (``block_source`` BGRA, warp, ``patch_bgr``, encode).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data.build.rendering import block_source, patch_bgr, warp_patch
from bearing_data.geometry import patch_affine
from bearing_data.io.codecs import encode_image

_FLAGS = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
_MODES = {"constant": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT_101}


def _city(path: Path | None) -> np.ndarray:
    """The city as BGR: a GeoTIFF's first three bands, or a synthetic 4096 px city."""
    if path is None:
        from bearing_data.sources.synth import generate_city

        return np.ascontiguousarray(generate_city(4096, 0.25, 7).rgb[..., ::-1])
    import rasterio

    with rasterio.open(path) as ds:
        rgb = np.empty((ds.height, ds.width, 3), np.uint8)
        ds.read([1, 2, 3], out=np.moveaxis(rgb, -1, 0))
    return np.ascontiguousarray(rgb[..., ::-1])


def _rounds(ways: dict[str, Callable[[], object]], rounds: int, n: int) -> dict[str, list[float]]:
    """CPU microseconds per patch of each way, per round, the ways alternating."""
    out: dict[str, list[float]] = {k: [] for k in ways}
    for _ in range(rounds):
        for name, f in ways.items():
            start = time.thread_time()
            f()
            out[name].append((time.thread_time() - start) / n * 1e6)
    return out


def _report(title: str, times: dict[str, list[float]]) -> None:
    print(title)
    for name, v in times.items():
        print(f"  {name:34s} fastest {min(v):6.0f} us  median {statistics.median(v):6.0f} us")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--city", type=Path, default=None, help="a 3-band GeoTIFF (default: synth)")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    city = _city(args.city)
    view = city[1000:1880, 1000:1880]  # a strided view, as a block's window of the city is
    rng = np.random.default_rng(args.seed)
    n = 100
    affines = patch_affine(
        300 + rng.random(n) * 280, 300 + rng.random(n) * 280, 256, rng.random(n) * 360
    )
    bgr, bgra = np.ascontiguousarray(view), cv2.cvtColor(view, cv2.COLOR_BGR2BGRA)

    for border, mode in _MODES.items():

        def warp(src: np.ndarray, mode: int = mode) -> list[np.ndarray]:
            return [
                cv2.warpAffine(src, a, (256, 256), flags=_FLAGS, borderMode=mode) for a in affines
            ]

        same = all(
            np.array_equal(p3, p4[..., :3]) for p3, p4 in zip(warp(bgr), warp(bgra), strict=True)
        )
        times = _rounds({"3 channels": lambda: warp(bgr), "4 channels": lambda: warp(bgra)},
                        args.rounds, n)  # fmt: skip
        _report(f"warp, {border} border (the same pixels: {'yes' if same else 'NO'})", times)

    def before() -> list[bytes]:
        src = np.ascontiguousarray(view)
        return [encode_image(warp_patch(src, a, 256, border="reflect"), "jpg", 95, bgr=True)
                for a in affines]  # fmt: skip

    def after() -> list[bytes]:
        src = block_source(view, "reflect")
        return [encode_image(patch_bgr(warp_patch(src, a, 256, border="reflect")), "jpg", 95,
                             bgr=True) for a in affines]  # fmt: skip

    same_bytes = before() == after()
    times = _rounds({"BGR crop (before)": before, "block_source + patch_bgr": after},
                    args.rounds, n)  # fmt: skip
    _report(f"reflect sample step: warp + q95 encode (the same JPEG bytes: "
            f"{'yes' if same_bytes else 'NO'})", times)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
