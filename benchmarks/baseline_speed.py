"""Throughput of the baselines (queries per second) on a satellite-view dataset.

Usage::

    python benchmarks/baseline_speed.py [--dataset DIR] [--samples 490] [--split all]
        [--method NAME ...] [--workdir DIR] [--json OUT]

Without ``--dataset`` it builds the demo recipe (one 2048 px city, 4,900 samples) in a
temporary folder. Each method predicts the same ``--samples`` samples, evenly spaced over the
split (about 10 per block on the demo, like a 10 % test split), through
``bearing_data.evaluation.predict_rows``: samples are grouped by block, so per-block work
(tile descriptors, the mosaic's SIFT keypoints) is done once per block and shared. Reported:
queries/s including image loading, queries/s of the localizer alone, and the MLE as a sanity
check. One process, one thread of OpenCV's choosing.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data.build import build
from bearing_data.evaluation import (
    BASELINES,
    EvalDataset,
    evaluate,
    make_localizer,
    predict_rows,
    subsample,
)
from bearing_data.recipes import load_recipe

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path)
    ap.add_argument("--samples", type=int, default=490)
    ap.add_argument("--split", default="all")
    ap.add_argument("--method", action="append")
    ap.add_argument("--workdir", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="baseline-speed-", dir=args.workdir))
    try:
        root = args.dataset
        if root is None:
            root = tmp / "demo"
            build(load_recipe(REPO / "recipes" / "demo.yaml"), root)
        ds = EvalDataset(root)
        rows = subsample(ds.split(args.split), args.samples)
        methods = args.method or [*BASELINES, "oracle+noise"]
        results = []
        print(f"{len(rows)} samples of '{args.split}' in {root}")
        print(f"{'method':<18} {'queries/s':>10} {'localizer/s':>12} {'MLE (m)':>8} failures")
        for name in methods:
            t0 = time.perf_counter()
            preds, stats = predict_rows(make_localizer(name), ds, rows)
            wall = time.perf_counter() - t0
            mle = evaluate(ds, preds, args.split, partial=True).overall.mle
            only = stats.n / stats.predict_seconds if stats.predict_seconds > 0 else float("inf")
            results.append({"method": name, "n": stats.n, "seconds": wall,
                            "queries_per_second": stats.n / wall, "localizer_per_second": only,
                            "mle_m": mle, "failures": stats.failures})  # fmt: skip
            fails = "-" if stats.failures is None else str(stats.failures)
            print(f"{name:<18} {stats.n / wall:>10.1f} {only:>12.1f} {mle:>8.2f} {fails}")
        if args.json:
            args.json.write_text(json.dumps(results, indent=2) + "\n")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
