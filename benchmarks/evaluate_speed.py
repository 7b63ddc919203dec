"""Speed of ``bearing-data evaluate``: 9,000 predictions, every metric, no plots (target < 2 s).

Usage::

    python benchmarks/evaluate_speed.py [--dataset DIR] [--n 9000] [--repeat 5] [--workdir DIR]
        [--json OUT]

Without ``--dataset`` it builds a one-city synthetic dataset large enough for ``--n`` samples
(2048 px at 0.25 m/px, 49 blocks, ``ceil(n / 49)`` poses per block) in a temporary folder.
Predictions are the truth plus Gaussian noise (3 m, 5 deg) for the first ``--n`` samples,
written as CSV. Two measurements, each the fastest of ``--repeat`` runs:

1. **library** -- ``read_predictions`` + ``evaluate`` (Recall@1, LSR/HSR at six radii,
   MLE/MedLE/MHE/MedHE, overall and per city, geodesic distances), as the command does;
2. **command** -- ``bearing-data evaluate DATASET PRED --split all --out DIR`` as a subprocess:
   interpreter start-up, imports and writing evaluation.json/.md and errors.csv included.

Each is marked PASS or FAIL against the 2 s target.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data.build import build
from bearing_data.evaluation import EvalDataset, evaluate, read_predictions, write_predictions
from bearing_data.geometry import heading_to_vector
from bearing_data.recipes import parse_recipe

TARGET_S = 2.0


def make_dataset(root: Path, n: int) -> Path:
    per_block = math.ceil(n / 49)
    recipe = parse_recipe(
        {"name": "eval-speed", "seed": 1, "sampling": {"per_block": per_block},
         "cities": [{"id": "s1bc", "synthetic": {"seed": 1, "size": 2048}}]},
        root.parent,
    )  # fmt: skip
    build(recipe, root)
    return root


def make_predictions(ds: EvalDataset, n: int, path: Path) -> Path:
    rows = ds.split("all").head(n)
    rng = np.random.default_rng(0)
    unit = ds.city(str(rows["city_id"].iloc[0])).norm_unit
    noise_px = 3.0 / 0.25
    c, s = heading_to_vector(rows["heading_deg"].to_numpy() + rng.normal(0, 5.0, len(rows)))
    df = pd.DataFrame({
        "sample_id": rows["sample_id"].astype(str),
        "x_pred": rows["x_norm"] + rng.normal(0, noise_px / unit, len(rows)),
        "y_pred": rows["y_norm"] + rng.normal(0, noise_px / unit, len(rows)),
        "cos_pred": c, "sin_pred": s,
    })  # fmt: skip
    return write_predictions(df, path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path)
    ap.add_argument("--n", type=int, default=9000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--workdir", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="eval-speed-", dir=args.workdir))
    try:
        root = args.dataset or make_dataset(tmp / "ds", args.n)
        ds = EvalDataset(root)
        pred = make_predictions(ds, args.n, tmp / "pred.csv")
        lib = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            report = evaluate(EvalDataset(root), read_predictions(pred), "all", partial=True)
            lib.append(time.perf_counter() - t0)
        assert report.overall.n == args.n, report.overall.n
        cmd = []
        exe = [sys.executable, "-c", "from bearing_data.cli import main; main()"]
        for i in range(args.repeat):
            t0 = time.perf_counter()
            argv = [*exe, "evaluate", str(root), str(pred), "--split", "all", "--partial"]
            subprocess.run([*argv, "--out", str(tmp / f"out{i}")], check=True, capture_output=True)
            cmd.append(time.perf_counter() - t0)
        res = {"n": args.n, "library_s": min(lib), "command_s": min(cmd), "library_runs": lib,
               "command_runs": cmd, "target_s": TARGET_S}  # fmt: skip
        print(f"evaluate {args.n} predictions (all metrics, no plots), best of {args.repeat}:")
        for key, label in (("library_s", "library (read + evaluate)"), ("command_s", "command")):
            verdict = "PASS" if res[key] < TARGET_S else "FAIL"
            print(f"  {label:<28} {res[key]:6.3f} s   target < {TARGET_S} s  {verdict}")
        print(f"  MLE {report.overall.mle:.2f} m, MHE {report.overall.mhe:.2f} deg (sanity)")
        if args.json:
            args.json.write_text(json.dumps(res, indent=2) + "\n")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
