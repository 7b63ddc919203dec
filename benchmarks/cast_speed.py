"""The UAV renderer's ray cast alone (``uav.raycast.cast``), this checkout against another, and
whether their outputs are the same bits.

On the views of ``render_speed.py`` (a synthetic 2048 px city, seed 1, tilt 0-30 deg), each
side runs in a child process with ``PYTHONPATH`` on its checkout, OpenCV on one thread: the
cast of every view ``--rounds`` times (CPU seconds, the fastest round reported), then a
sha256 over every output array of every view (hit coordinates, heights, distances, walls).
With ``--baseline CHECKOUT`` the two sides alternate ``--pairs`` times, baseline first; the
script prints each run, the ratio within each pair and whether the digests agree (exit 1 when
they do not: a change meant to keep the bits did not).

    python benchmarks/cast_speed.py                               # this checkout only
    python benchmarks/cast_speed.py --baseline /tmp/old --pairs 3 # a worktree of older code
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def child(views: int, rounds: int) -> dict[str, Any]:
    """Time the cast on this interpreter's ``bearing_data`` and digest its outputs."""
    import cv2
    import numpy as np
    from render_speed import bench_views  # this script's folder is on the path

    from bearing_data.recipes import UavSpec
    from bearing_data.sources.synth.io import synthetic_city
    from bearing_data.uav import Surface
    from bearing_data.uav.raycast import cast

    cv2.setNumThreads(1)
    city = synthetic_city("bench", seed=1, size=2048)
    assert city.dsm is not None
    surface = Surface.of(city.dsm)
    cams = [cam for cam, _ in bench_views(city, views, UavSpec(tilt_deg=(0.0, 30.0)))]
    for cam in cams[:3]:  # compile or load the kernels
        cast(surface, cam)
    times = []
    for _ in range(rounds):
        c0 = time.process_time()
        for cam in cams:
            cast(surface, cam)
        times.append((time.process_time() - c0) / views)
    digest = hashlib.sha256()
    for cam in cams:
        hits = cast(surface, cam)
        for a in (hits.mx, hits.my, hits.z, hits.dist_m, hits.wall):
            digest.update(np.ascontiguousarray(a).tobytes())
    return {"ms_per_view": 1000 * min(times), "rounds_ms": [1000 * t for t in times],
            "sha256": digest.hexdigest()}  # fmt: skip


def run_side(checkout: Path, views: int, rounds: int) -> dict[str, Any]:
    """:func:`child` in a fresh interpreter on ``checkout``'s code."""
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    here = str(REPO / "benchmarks")
    code = (
        f"import sys, json; sys.path.insert(0, {here!r}); "
        f"from cast_speed import child; print(json.dumps(child({views}, {rounds})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd="/", check=True, capture_output=True, text=True
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--views", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5, help="casts of every view per run")
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout of older code")
    ap.add_argument("--pairs", type=int, default=3, help="runs of each side, alternating")
    args = ap.parse_args()
    sides = {"this": REPO} if args.baseline is None else {"baseline": args.baseline, "this": REPO}
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in sides}
    for k in range(args.pairs if args.baseline is not None else 1):
        for name, checkout in sides.items():
            r = run_side(checkout.resolve(), args.views, args.rounds)
            runs[name].append(r)
            ms, digest = r["ms_per_view"], r["sha256"][:12]
            print(f"  {name:<8} run {k + 1}: {ms:.3f} ms a view (fastest of {args.rounds}), "
                  f"outputs {digest}", flush=True)  # fmt: skip
    if args.baseline is None:
        return 0
    ratios = sorted(b["ms_per_view"] / t["ms_per_view"]
                    for b, t in zip(runs["baseline"], runs["this"], strict=True))  # fmt: skip
    same = {r["sha256"] for rs in runs.values() for r in rs}
    print(f"baseline / this within each pair: {', '.join(f'{x:.3f}' for x in ratios)} "
          f"(median {ratios[len(ratios) // 2]:.3f}); outputs "
          f"{'the same bits' if len(same) == 1 else 'DIFFER'}")  # fmt: skip
    return 0 if len(same) == 1 else 1


if __name__ == "__main__":
    raise SystemExit(main())
