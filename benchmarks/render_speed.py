"""Speed of the UAV view renderer: views per second in one process at 256 x 256.

Usage::

    python benchmarks/render_speed.py [--size 2048] [--views 300] [--tilt 0,30] [--repeat 3]
        [--cv2-threads 1] [--plain] [--json OUT]

On a synthetic city (``sources.synth.io.synthetic_city``, seed 1, with its DSM) the script
draws ``--views`` poses (sub-pixel centres, uniform headings, tilts uniform in ``--tilt``) and
the per-sample photometric values of the default recipe (exposure, white balance, gamma, haze,
extra shadows for half the views; ``--plain`` switches them off), then times:

1. **dsm** -- ``bearing_data.uav.render_view`` with DSM parallax (ray march, occlusion, walls):
   the figure issue #19's target (>= 250 views/s on one core, photometric gap included, JPEG
   encode excluded) is about;
2. **dsm+jpeg** -- the same plus the JPEG encode a build does (quality 95);
3. **flat** -- ``render_view`` without a DSM (the plane homography only);
4. **satellite** -- ``bearing_data.build.rendering.extract_patch`` for the same poses, for scale.

OpenCV runs on ``--cv2-threads`` threads (default 1: one process, one core). Each measurement
runs ``--repeat`` times; the fastest run is reported with its CPU time / wall time ratio (well
below 1 means the process waited for a CPU on a shared machine) and the rate that CPU time
alone would give. Then a per-stage profile of the dsm run: the share of its CPU time spent in
each stage of ``render_view`` (the stage functions timed one call at a time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import bearing_data.uav.kernels as kernels_module
import bearing_data.uav.raycast as raycast_module
import bearing_data.uav.render as render_module

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data.build.rendering import extract_patch
from bearing_data.geometry import patch_corners
from bearing_data.io.codecs import encode_image
from bearing_data.recipes import UavHaze, UavPhotometric, UavShadow, UavSpec
from bearing_data.sources.synth.io import synthetic_city
from bearing_data.uav import Surface, UavCamera, draw_view_params, ground_height, render_view
from bearing_data.uav.render import ViewParams

TARGET = 250.0

#: The stages of ``render_view`` timed by the profile: (function in bearing_data.uav.render,
#: .raycast or .kernels, label).
STAGES = (
    ("_height_range", "height range under the view (corner rays, DSM block min/max)"),
    ("cast_kernel", "ray cast (rays, block and cell traversal, walls)"),
    ("_shadow_mask", "extra shadows (sun-ray march, resize, blur)"),
    ("_lut", "exposure/white balance/gamma table"),
    ("finish_kernel", "finish (wall shade, shadows, haze, rounding, table)"),
)


def _time(fn: Callable[[], None], repeat: int) -> dict[str, float]:
    best: dict[str, float] = {}
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        if not best or wall < best["wall_s"]:
            best = {"wall_s": wall, "cpu_s": cpu}
    return best


def _profile(run: Callable[[], None]) -> tuple[float, dict[str, float]]:
    """CPU seconds of one run and of each stage in it (stage functions wrapped meanwhile; a
    stage's time excludes the stages it calls)."""
    spent = {name: 0.0 for name, _ in STAGES}
    saved: list[tuple[Any, str, Any]] = []
    stack: list[float] = []

    def wrap(fn: Callable[..., Any], name: str) -> Callable[..., Any]:
        def timed(*a: Any, **k: Any) -> Any:
            t0 = time.thread_time()
            stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                inner = stack.pop()
                took = time.thread_time() - t0
                spent[name] += took - inner
                if stack:
                    stack[-1] += took

        return timed

    for name, _ in STAGES:
        for mod in (render_module, raycast_module, kernels_module):
            if hasattr(mod, name):
                saved.append((mod, name, getattr(mod, name)))
                setattr(mod, name, wrap(getattr(mod, name), name))
    try:
        t0 = time.thread_time()
        run()
        total = time.thread_time() - t0
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)
    return total, spent


def bench_views(city: Any, n: int, spec: UavSpec) -> list[tuple[UavCamera, ViewParams]]:
    """``n`` 256 px views over ``city`` (its DSM and GSD): positions at least 160 px inside it
    and headings from seed 0, each view's tilt and photometric draw from its own seed (also
    ``cast_speed.py``'s views)."""
    rng = np.random.default_rng(0)
    margin, size = 160.0, city.dsm.shape[1]
    gsd = city.georef.gsd
    height = spec.height_for(256 * gsd)
    views = []
    for i in range(n):
        u, v = (float(x) for x in rng.uniform(margin, size - margin, 2))
        heading = float(rng.uniform(0, 360))
        params = draw_view_params(np.random.default_rng([7, i]), spec)
        g = ground_height(city.dsm, patch_corners(u, v, 256, heading))
        views.append((UavCamera(u, v, gsd, 256, heading, params.tilt_deg, height, g), params))
    return views


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=2048, help="synthetic city side, px")
    ap.add_argument("--views", type=int, default=300)
    ap.add_argument("--tilt", default="0,30", help="tilt range MIN,MAX in degrees")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cv2-threads", type=int, default=1)
    ap.add_argument("--plain", action="store_true", help="no photometric gap")
    ap.add_argument("--json", type=Path, default=None, help="save the results here")
    args = ap.parse_args()
    cv2.setNumThreads(args.cv2_threads)
    lo, hi = (float(x) for x in args.tilt.split(","))

    t0 = time.perf_counter()
    city = synthetic_city("bench", seed=1, size=args.size)
    synth_s = time.perf_counter() - t0
    bgr, dsm = city.bgr, city.dsm
    assert dsm is not None
    dsm_max = float(dsm.max())
    surface = Surface.of(dsm)
    spec = UavSpec(tilt_deg=(lo, hi))
    if args.plain:
        spec = UavSpec(
            tilt_deg=(lo, hi),
            photometric=UavPhotometric(enabled=False),
            haze=UavHaze(enabled=False),
            shadow=UavShadow(enabled=False),
        )
    views = bench_views(city, args.views, spec)

    def dsm_only() -> None:
        for cam, p in views:
            render_view(bgr, surface, cam, p, spec)

    def dsm_jpeg() -> None:
        for cam, p in views:
            encode_image(render_view(bgr, surface, cam, p, spec), "jpg", 95, bgr=True)

    def flat() -> None:
        for cam, p in views:
            render_view(bgr, None, cam, p, spec)

    def satellite() -> None:
        for cam, _ in views:
            extract_patch(bgr, cam.u, cam.v, cam.heading_deg, 256)

    dsm_only()  # warm caches
    results: dict[str, Any] = {}
    for name, fn in (("dsm", dsm_only), ("dsm+jpeg", dsm_jpeg), ("flat", flat),
                     ("satellite", satellite)):  # fmt: skip
        t = _time(fn, args.repeat)
        results[name] = {**t, "views_per_s": args.views / t["wall_s"],
                         "cpu_views_per_s": args.views / max(t["cpu_s"], 1e-9),
                         "cpu_over_wall": t["cpu_s"] / t["wall_s"]}  # fmt: skip

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, load {load[0]:.2f}; "
          f"OpenCV {cv2.__version__} on {args.cv2_threads} thread(s)")  # fmt: skip
    print(f"city: synthetic {args.size} px (DSM max {dsm_max:.1f} m, made in {synth_s:.1f} s); "
          f"{args.views} views at 256x256, tilt {lo:g}-{hi:g} deg, "
          f"{'no photometric gap' if args.plain else 'default photometric gap'}")  # fmt: skip
    print(f"{'run':<10} {'views/s':>9} {'ms/view':>9} {'cpu/wall':>9} {'cpu views/s':>12}")
    for name, r in results.items():
        print(f"{name:<10} {r['views_per_s']:>9.1f} {1000 / r['views_per_s']:>9.2f} "
              f"{r['cpu_over_wall']:>9.2f} {r['cpu_views_per_s']:>12.1f}")  # fmt: skip
    total, spent = _profile(dsm_only)
    stages = {label: spent[name] / total for name, label in STAGES}
    stages["colour remap (cv2.remap) and the rest of render_view"] = 1.0 - sum(stages.values())
    print(f"profile of the dsm run ({1000 * total / args.views:.2f} ms CPU per view):")
    for label, share in stages.items():
        print(f"  {share:6.1%}  {label}")
    rate = results["dsm"]["views_per_s"]
    verdict = "PASS" if rate >= TARGET else "FAIL"
    print(f"target >= {TARGET:.0f} views/s with DSM parallax on one core: {rate:.1f} "
          f"(CPU-time rate {results['dsm']['cpu_views_per_s']:.1f}) -> {verdict}")  # fmt: skip
    results["profile"] = stages
    if args.json is not None:
        saved = {"args": {k: str(v) for k, v in vars(args).items()}, "load": list(load)}
        args.json.write_text(json.dumps({**saved, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
