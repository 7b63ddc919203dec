"""The satellite-view patch warp of a block's crop with three channels against four, under
each border mode, and the sample step's warp + encode from the BGR crop against the
``block_source`` (BGRA) the step warps from.

Usage (from the repository root, ``PYTHONPATH=$PWD``)::

    python benchmarks/warp_channels.py                            # a synthetic 4096 px city
    python benchmarks/warp_channels.py --city /tmp/b90k/cities/34bc/rsi.tif --rounds 12

One thread (OpenCV's own threads off). An 880 px crop of the city and 100 random poses inside
it; per round, each way warps (or warps and encodes) all 100 patches, the ways alternating.
Each patch is let go before the next is made, as in the sample step (a list of 100 patches is
19.6 MB that a fresh process faults in, which once hid the four channels' gain). Printed: CPU
microseconds per patch (the fastest round and the median) and whether the ways give the same
pixels (warps) or the same JPEG bytes (warp + encode).

* ``warp``: ``cv2.warpAffine`` of the BGR crop and of its BGRA copy, bilinear, ``constant``
  and ``reflect`` borders;
* ``step``: per border, warp + q95 JPEG encode from the BGR crop, and from ``block_source``
  with the BGRA patch handed to ``encode_image`` (the sample step's way).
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

from bearing_data.build.rendering import block_source, warp_patch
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
    bgr, bgra = np.ascontiguousarray(view), block_source(view)

    for border, mode in _MODES.items():

        def warp(src: np.ndarray, mode: int = mode) -> None:
            for a in affines:
                cv2.warpAffine(src, a, (256, 256), flags=_FLAGS, borderMode=mode)

        same = all(
            np.array_equal(
                cv2.warpAffine(bgr, a, (256, 256), flags=_FLAGS, borderMode=mode),
                cv2.warpAffine(bgra, a, (256, 256), flags=_FLAGS, borderMode=mode)[..., :3],
            )
            for a in affines
        )
        times = _rounds({"3 channels": lambda: warp(bgr), "4 channels": lambda: warp(bgra)},
                        args.rounds, n)  # fmt: skip
        _report(f"warp, {border} border (the same pixels: {'yes' if same else 'NO'})", times)

    for border in _MODES:

        def step(src: np.ndarray, border: str = border) -> list[bytes]:
            return [encode_image(warp_patch(src, a, 256, border=border), "jpg", 95, bgr=True)
                    for a in affines]  # fmt: skip

        same_bytes = step(bgr) == step(bgra)
        times = _rounds({"BGR crop": lambda: step(bgr), "block_source (BGRA)": lambda: step(bgra)},
                        args.rounds, n)  # fmt: skip
        _report(f"sample step, {border} border: warp + q95 encode (the same JPEG bytes: "
                f"{'yes' if same_bytes else 'NO'})", times)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
