"""The honest CPU result: train the ``tiny`` Bearing-UAV model on a leak-free split and score it
against the baselines on the held-out test split, in one command.

Usage (from the repository root, ``pip install -e ".[model]"``)::

    nice -n 10 python benchmarks/model_honest.py --out runs/honest        # about 45 minutes
    python benchmarks/model_honest.py --out runs/quick --minutes 5 --limit 1000 --n-routes 0

Steps, each skipped when its output is already there:

1. build ``--recipe`` (default ``recipes/bearing-uav-90k.yaml``: four synthetic 4096 px cities,
   90,000 satellite-view samples) into ``--dataset``;
2. ``bearing-data split --strategy region --cell 5`` (default buffer 2: no footprint overlap and
   no shared tile between train and test);
3. train ``--config`` (default ``recipes/model-tiny.yaml``, plus any ``--set`` overrides) for
   ``--minutes`` of CPU time into ``--out``;
4. the tile feature table (``--out``/features.npz);
5. ``bearing-data benchmark``'s run over the test split (all of it, or ``--limit`` evenly spaced
   samples) with m2t-oracle, m2t-retrieval, feature-matching and the trained model
   (``bearing-uav``), plus ``--n-routes`` navigation routes per city.

Writes ``--out``/benchmark/ (benchmark.md, benchmark.json, predictions and evaluations per
method) and ``--out``/honest.md: the table, the training summary and the model's efficiency.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", type=Path, default=Path("honest-dataset"))
    p.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    p.add_argument("--config", type=Path, default=REPO / "recipes" / "model-tiny.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    p.add_argument("--out", type=Path, default=Path("runs/honest"))
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--cell", type=int, default=5)
    p.add_argument("--limit", type=int, default=None, help="score N evenly spaced test samples")
    p.add_argument("--n-routes", type=int, default=1, help="navigation routes per city")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)

    import torch

    from bearing_data.build import build
    from bearing_data.evaluation import BASELINES, EvalDataset, run_benchmark
    from bearing_data.model import (
        FeatureTable,
        apply_overrides,
        compute_features,
        load_config,
        load_run,
        model_info,
        train,
    )
    from bearing_data.recipes import load_recipe
    from bearing_data.splits import split_dataset

    torch.set_num_threads(args.threads)
    t_all = time.perf_counter()
    ds_root: Path = args.dataset
    if not (ds_root / "metadata.csv").is_file():
        print(f"building {args.recipe} into {ds_root} ...", flush=True)
        build(load_recipe(args.recipe), ds_root)
    header = pd.read_csv(ds_root / "metadata.csv", nrows=0).columns
    manifest = json.loads((ds_root / "manifest.json").read_text())
    split_info = manifest.get("split", {})
    if "split" not in header or split_info.get("strategy") != "region":
        print(f"splitting {ds_root} by region (cell {args.cell}) ...", flush=True)
        split_dataset(ds_root, strategy="region", cell=args.cell)
        split_info = json.loads((ds_root / "manifest.json").read_text())["split"]

    cfg = apply_overrides(
        load_config(args.config),
        [*args.overrides, f"train.max_minutes={args.minutes}", f"train.threads={args.threads}"],
    )
    run: Path = args.out
    if not (run / "best.pt").is_file():
        train(ds_root, cfg, run, overwrite=True, log=lambda s: print(s, flush=True))
    summary = json.loads((run / "metrics.json").read_text())["summary"]

    feats = run / "features.npz"
    loaded = load_run(run, "best", threads=args.threads)
    if not feats.is_file():
        compute_features(loaded.model, ds_root, checkpoint=loaded.checkpoint).save(feats)
    FeatureTable.load(feats)  # readable

    ds = EvalDataset(ds_root)
    methods = [*BASELINES, "bearing-uav"]
    params = {"bearing-uav": {"run": str(run), "features": str(feats), "threads": args.threads}}
    report = run_benchmark(
        ds, "test", methods=methods, params=params, n_routes=args.n_routes, limit=args.limit,
        out_dir=run / "benchmark", log=lambda s: print(s, flush=True),
    )  # fmt: skip
    info = model_info(loaded.config.model, image_size=256, threads=args.threads, model=None)
    info_native = model_info(
        loaded.config.model, image_size=loaded.config.model.image_size, threads=args.threads
    )
    lines = [
        f"# Honest CPU result ({time.strftime('%Y-%m-%d %H:%M')})",
        "",
        f"dataset {ds_root} (recipe {args.recipe.name}), split {split_info.get('strategy')} "
        f"cell {split_info.get('cell')} buffer {split_info.get('buffer')}, counts "
        f"{split_info.get('counts')}; {report.n_samples} test samples scored",
        "",
        report.to_markdown(),
        f"training: {summary['steps']} steps ({summary['epochs']:.2f} epochs) in "
        f"{summary['elapsed_s'] / 60:.1f} min, best val loss {summary['best_val_loss']:.4f} at "
        f"step {summary['best_step']}; config {args.config.name} + {args.overrides}",
        "",
        f"model: {info.params:,} parameters, {info.size_mb:.2f} MB; "
        f"{info.gflops_step:.3f} GFLOPs per step at 256 px "
        f"({info_native.gflops_step:.3f} at {info_native.image_size} px); "
        f"step {info_native.step_ms:.1f} ms at {info_native.image_size} px, "
        f"{info.step_ms:.1f} ms at 256 px ({args.threads} threads)",
        "",
        f"total {(time.perf_counter() - t_all) / 60:.1f} min",
    ]
    for note in report.notes:
        lines.append(f"note: {note}")
    text = "\n".join(lines) + "\n"
    (run / "honest.md").write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
