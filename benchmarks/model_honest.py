"""The honest CPU result: every option and the checkpoint chosen on VAL alone, TEST scored once.

Usage (from the repository root, ``pip install -e ".[model]"``)::

    nice -n 10 python benchmarks/model_honest.py --out runs/honest --minutes 30   # 3 x 30 min
    python benchmarks/model_honest.py --recipe recipes/demo.yaml --dataset demo-ds \\
        --cell 2 --out runs/quick --steps 20 --val-limit 200 --limit 200 --n-routes 1

Steps (:func:`bearing_data.model.protocol.run_protocol` does 3-6):

1. build ``--recipe`` (default ``recipes/bearing-uav-90k.yaml``) into ``--dataset`` if missing;
2. ``bearing-data split --strategy region --cell C`` if the dataset has no region split
   (default buffer: no footprint overlap and no shared tile between any two splits);
3. train every candidate (``--candidates FILE``: a YAML mapping ``name: [K=V, ...]``; default
   the README's three: the paper's loss; with the heading warm-up; warm-up + 0.5/0.5 loss +
   anneal) on ``--config`` + ``--set`` for the same budget (``--minutes`` or ``--steps``) into
   ``--out``/candidates/NAME; each keeps its checkpoint of lowest val loss (``best.pt``);
4. score each candidate's ``best.pt`` on VAL (all of it, or ``--val-limit`` evenly spaced
   samples) and choose by ``--rule`` (``mle``: lowest val MLE, ties by val MHE; ``mhe``);
5. only then: the chosen run's tile feature table and one benchmark on TEST (``--limit``
   evenly spaced samples, ``--n-routes`` routes per city) with the baselines;
6. ``--out``/protocol.json (schemas/protocol.schema.json) and protocol.md: every val number,
   the rules, the choice, the single test score. Running it again on the same ``--out``
   refuses to score test a second time unless ``--rescore-test`` (recorded as such).

Every candidate run records the dataset/split fingerprint and is refused on another split.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", type=Path, default=Path("honest-dataset"))
    p.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    p.add_argument("--config", type=Path, default=REPO / "recipes" / "model-tiny.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V",
                   help="override shared by every candidate")  # fmt: skip
    p.add_argument("--candidates", type=Path, default=None, help="YAML: name: [K=V, ...]")
    p.add_argument("--out", type=Path, default=Path("runs/honest"))
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, help="per candidate (default 30)")
    budget.add_argument("--steps", type=int, default=None, help="per candidate, instead")
    p.add_argument("--rule", choices=("mle", "mhe"), default="mle")
    p.add_argument("--cell", type=int, default=5)
    p.add_argument("--val-limit", type=int, default=None, help="score N evenly spaced val samples")
    p.add_argument("--limit", type=int, default=None, help="score N evenly spaced test samples")
    p.add_argument("--n-routes", type=int, default=1, help="navigation routes per city")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--rescore-test", action="store_true", help="score test again (recorded)")
    args = p.parse_args(argv)

    import torch

    from bearing_data.build import build
    from bearing_data.errors import BearingDataError
    from bearing_data.io.manifest import read_manifest
    from bearing_data.model import model_info
    from bearing_data.model.protocol import (
        DEFAULT_CANDIDATES,
        ProtocolOptions,
        read_candidates,
        run_protocol,
    )
    from bearing_data.recipes import load_recipe
    from bearing_data.splits import split_dataset

    torch.set_num_threads(args.threads)
    ds_root: Path = args.dataset
    try:
        notes = []
        if not (ds_root / "metadata.csv").is_file():
            print(f"building {args.recipe} into {ds_root} ...", flush=True)
            build(load_recipe(args.recipe), ds_root)
        if read_manifest(ds_root).get("split", {}).get("strategy") != "region":
            print(f"splitting {ds_root} by region (cell {args.cell}) ...", flush=True)
            split_dataset(ds_root, strategy="region", cell=args.cell)
            notes.append(f"split here: region, cell {args.cell}, default buffer")
        opts = ProtocolOptions(
            config=args.config,
            overrides=tuple(args.overrides),
            candidates=read_candidates(args.candidates) if args.candidates else DEFAULT_CANDIDATES,
            minutes=None if args.steps else (args.minutes or 30.0),
            steps=args.steps,
            rule=args.rule,
            val_limit=args.val_limit,
            test_limit=args.limit,
            n_routes=args.n_routes,
            threads=args.threads,
            notes=notes,
        )
        doc = run_protocol(
            ds_root, args.out, opts, rescore_test=args.rescore_test,
            log=lambda s: print(s, flush=True),
        )  # fmt: skip
    except BearingDataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    from bearing_data.model import load_run

    loaded = load_run(args.out / doc["candidates"][0]["run"], "best")
    info = model_info(loaded.config.model, image_size=256, threads=args.threads)
    text = (args.out / "protocol.md").read_text()
    print(text)
    print(
        f"model: {info.params:,} parameters, {info.size_mb:.2f} MB, {info.gflops_step:.3f} "
        f"GFLOPs per step at 256 px, {info.step_ms:.1f} ms per step ({args.threads} threads); "
        f"total {doc['seconds'] / 60:.1f} min"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
