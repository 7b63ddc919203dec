"""Feature matching against a synthetic city's query epochs: is the gap a knob?

Usage (from the repository root, ``PYTHONPATH=.``)::

    python benchmarks/query_gap.py                      # 2048 px at 0.25 m, seeds 3, 4 poses/block
    python benchmarks/query_gap.py --size 2048 --seeds 3 7 --per-block 8 --json gap.json

For each seed it synthesises the city (the reference) and its query epoch at every gap
(``--gaps``), timing both (fastest of ``--repeat``). The poses are the dataset's: every
block's ``draw_poses`` over its sampling window from ``seeds.block_seed`` (``--per-block`` of
them). Each pose's 256 px patch is cut with ``build.rendering.extract_patch`` from the query
epoch and, like the dataset's patches and tiles, stored as JPEG (quality 95); the
``feature-matching`` baseline (``FeatureMatching.predict``: SIFT, ratio test, RANSAC
similarity) localises it against its block's four reference tiles. Per gap it reports the
mean absolute grey difference of the query patch from the reference patch at the same pose
(both as JPEG),
the localisation error (metres; a failed query counts at the block centre, as ``evaluate``
scores it) as mean with a block-cluster bootstrap 95 % interval and median, the share of
failed queries with its Wilson 95 % interval, the share more than 5 m off, and the epoch's
render time against the city's synthesis time.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bearing_data.build.rendering import extract_patch
from bearing_data.build.sampling import draw_poses
from bearing_data.evaluation.baselines import FeatureMatching
from bearing_data.evaluation.localizer import BlockContext
from bearing_data.geometry import GridSpec
from bearing_data.seeds import block_seed
from bearing_data.sources.synth import QueryEpochSpec, generate_city, generate_query_epoch

_Z = 1.959963984540054


def wilson(k: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval of a proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + _Z**2 / n
    mid = (p + _Z**2 / (2 * n)) / den
    half = _Z * math.sqrt(p * (1 - p) / n + _Z**2 / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def cluster_bootstrap(
    values: np.ndarray, clusters: np.ndarray, n: int = 2000
) -> tuple[float, float]:
    """95 % percentile interval of the mean, resampling whole clusters (blocks)."""
    rng = np.random.default_rng(0)
    ids = np.unique(clusters)
    sums = np.array([values[clusters == c].sum() for c in ids])
    counts = np.array([(clusters == c).sum() for c in ids])
    pick = rng.integers(len(ids), size=(n, len(ids)))
    means = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    return (float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5)))


def jpeg(image: np.ndarray, quality: int = 95) -> np.ndarray:
    """The image after a JPEG round trip (as the dataset stores patches and tiles)."""
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return np.asarray(cv2.imdecode(data, cv2.IMREAD_COLOR))


def timed(fn: Any, repeat: int) -> tuple[Any, float]:
    """fn()'s result and its least CPU time over ``repeat`` calls (one OpenCV thread, so CPU
    time is the wall time of an idle core; on a shared machine it ignores the waiting)."""
    best, out = math.inf, None
    for _ in range(repeat):
        start = time.process_time()
        out = fn()
        best = min(best, time.process_time() - start)
    return out, best


def grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)


def run_seed(args: argparse.Namespace, seed: int) -> list[dict[str, Any]]:
    """Every gap's figures for one synthetic city."""
    size, gsd, cid = args.size, args.gsd, f"s{seed}"
    city, t_city = timed(lambda: generate_city(size, gsd, seed), args.repeat)
    ref = np.ascontiguousarray(city.rgb[..., ::-1])
    grid = GridSpec(size, size, 256)
    t = grid.tile_size
    tiles = {
        (r, c): jpeg(np.ascontiguousarray(ref[t * r : t * r + t, t * c : t * c + t]))
        for r in range(grid.n_tile_rows)
        for c in range(grid.n_tile_cols)
    }
    blocks = []
    for block in grid.blocks():
        slots = grid.block_tiles(block)
        ctx = BlockContext(
            city_id=cid,
            block=block,
            center=grid.block_center(block),
            norm_unit=grid.norm_unit,
            tile_size=t,
            gsd_m=gsd,
            tiles=tuple(tiles[(s.row, s.col)] for s in slots),  # type: ignore[arg-type]
        )
        poses, _ = draw_poses(
            grid.sampling_window(block), args.per_block, block_seed(0, cid, block)
        )
        blocks.append((ctx, poses))
    rows = []
    fm = FeatureMatching()
    for gap in args.gaps:
        spec = QueryEpochSpec(gap=gap)
        epoch, t_epoch = timed(lambda s=spec: generate_query_epoch(size, gsd, seed, s), args.repeat)
        query = np.ascontiguousarray(epoch.rgb[..., ::-1])
        errs, fails, mads, cluster, heading = [], [], [], [], []
        for k, (ctx, poses) in enumerate(blocks):
            for p in poses:
                q = jpeg(extract_patch(query, p.u, p.v, p.heading_deg, 256))
                r = jpeg(extract_patch(ref, p.u, p.v, p.heading_deg, 256))
                mads.append(float(np.abs(grey(q) - grey(r)).mean()))
                pred = fm.predict(q, ctx)
                u, v = ctx.to_pixel(pred.x, pred.y)
                errs.append(math.hypot(u - p.u, v - p.v) * gsd)
                fails.append(bool(pred.extra.get("failed", False)))
                cluster.append(k)
                if pred.has_heading:
                    h = math.degrees(math.atan2(pred.sin, pred.cos))
                    heading.append(abs((((360 - h) % 360) - p.heading_deg + 180) % 360 - 180))
        e, f = np.array(errs), np.array(fails)
        lo, hi = wilson(int(f.sum()), len(f))
        mle_lo, mle_hi = cluster_bootstrap(e, np.array(cluster))
        rows.append(
            {
                "seed": seed,
                "gap": gap,
                "n": len(e),
                "mad_patch": float(np.mean(mads)),
                "mad_image": float(np.abs(grey(query) - grey(ref)).mean()),
                "mle_m": float(e.mean()),
                "mle_ci": [mle_lo, mle_hi],
                "medle_m": float(np.median(e)),
                "fail_rate": float(f.mean()),
                "fail_ci": [lo, hi],
                "off5_rate": float((e > 5.0).mean()),
                "mhe_deg_ok": float(np.mean(heading)) if heading else math.nan,
                "city_s": t_city,
                "epoch_s": t_epoch,
                "ratio": t_epoch / t_city,
                "changed_fraction": epoch.params["changed_fraction"],
            }
        )
        r_ = rows[-1]
        print(
            f"seed {seed} gap {gap:.2f}: n {r_['n']}  MAD patch {r_['mad_patch']:.1f} "
            f"(image {r_['mad_image']:.1f})  MLE {r_['mle_m']:.2f} m [{mle_lo:.2f}, {mle_hi:.2f}]  "
            f"MedLE {r_['medle_m']:.2f} m  failed {100 * r_['fail_rate']:.1f} % "
            f"[{100 * lo:.1f}, {100 * hi:.1f}]  >5 m {100 * r_['off5_rate']:.1f} %  "
            f"epoch {t_epoch:.2f} s / city {t_city:.2f} s = {r_['ratio']:.2f}x",
            flush=True,
        )
    return rows


def main() -> None:
    """Run every seed and gap; print one line per (seed, gap) and the pooled curve."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=2048, help="city width/height in pixels")
    parser.add_argument("--gsd", type=float, default=0.25, help="metres per pixel")
    parser.add_argument("--seeds", type=int, nargs="+", default=[3], help="synthetic city seeds")
    parser.add_argument("--gaps", type=float, nargs="+", default=[0.0, 0.25, 0.5, 0.75, 1.0])
    parser.add_argument("--per-block", type=int, default=4, help="query poses per block")
    parser.add_argument("--repeat", type=int, default=1, help="timing runs (fastest kept)")
    parser.add_argument("--json", type=Path, default=None, help="write every figure here")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    rows = [row for seed in args.seeds for row in run_seed(args, seed)]
    print("pooled over seeds:")
    for gap in args.gaps:
        sel = [r for r in rows if r["gap"] == gap]
        n = sum(r["n"] for r in sel)
        k = round(sum(r["fail_rate"] * r["n"] for r in sel))
        lo, hi = wilson(k, n)
        mle = sum(r["mle_m"] * r["n"] for r in sel) / n
        mad = sum(r["mad_patch"] * r["n"] for r in sel) / n
        ratio = max(r["ratio"] for r in sel)
        print(
            f"  gap {gap:.2f}: n {n}  MAD {mad:.1f}  MLE {mle:.2f} m  failed {100 * k / n:.1f} % "
            f"[{100 * lo:.1f}, {100 * hi:.1f}]  worst epoch/city time {ratio:.2f}x"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
