"""Time the split strategies and the leakage report (footprint overlap + shared tiles).

Usage (from the repository root, package installed)::

    python benchmarks/split_leakage.py                       # /tmp/b90k if built, + synthetic 90k
    python benchmarks/split_leakage.py --dataset demo-dataset --synthetic 0 --repeat 5

For a built dataset it times reading ``metadata.csv``, each strategy's assignment and its
leakage report, and one whole ``split_dataset`` call (read, assign, report, write
``metadata.csv`` + ``splits/`` + manifest) on a scratch copy holding only ``manifest.json``
and ``metadata.csv``, so the dataset itself is never modified. ``--synthetic N`` also times
the report on N poses generated in memory (4 cities of 15 x 15 blocks of 256 px, uniform
poses and headings, as ``recipes/bearing-uav-90k.yaml``): the grid-only path, no images.
Each strategy's row gives the counts, the share the buffers exclude, and footprint and tile
leakage for the three pairs. The target is under 30 s for 90,000 samples. Each timing is the
fastest of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data.seeds import split_rng
from bearing_data.splits import (
    DEFAULT_RATIOS,
    Ratios,
    assign_blocks,
    assign_random,
    assign_regions,
    leakage_report,
    pose_table,
    split_dataset,
)

RATIOS = Ratios(*DEFAULT_RATIOS)


def best_of(repeat: int, fn: Callable[[], Any]) -> tuple[float, Any]:
    """Fastest wall time of ``repeat`` calls, and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def synthetic_poses(n_target: int, seed: int = 0) -> pd.DataFrame:
    """About ``n_target`` poses: 4 cities of 15 x 15 blocks, 256 px tiles and patches."""
    cities, nb, tile = ("34bc", "36bc", "37bc", "38bc"), 15, 256
    per_block = max(1, round(n_target / (len(cities) * nb * nb)))
    rng = np.random.default_rng(seed)
    c, by, bx, _ = np.meshgrid(np.arange(len(cities)), np.arange(nb), np.arange(nb),
                               np.arange(per_block), indexing="ij")  # fmt: skip
    c, by, bx = c.ravel(), by.ravel(), bx.ravel()
    n = len(c)
    city = np.array(cities)[c]

    def tile_id(r: np.ndarray, col: np.ndarray) -> np.ndarray:
        rows = np.char.add(np.char.add(city, "_r"), r.astype(str))
        return np.asarray(np.char.add(rows, np.char.add("_c", col.astype(str))))

    return pd.DataFrame({
        "city_id": city, "block_x": bx, "block_y": by,
        "u": tile * (bx + 1) + rng.uniform(-tile / 2, tile / 2, n),
        "v": tile * (by + 1) + rng.uniform(-tile / 2, tile / 2, n),
        "heading_deg": rng.uniform(0, 360, n), "patch_size": np.full(n, float(tile)),
        "p1_path": tile_id(by, bx), "p2_path": tile_id(by, bx + 1),
        "p3_path": tile_id(by + 1, bx), "p4_path": tile_id(by + 1, bx + 1),
    })  # fmt: skip


def strategies(cell: int) -> dict[str, Callable[[pd.DataFrame], pd.Series]]:
    return {
        "random": lambda t: assign_random(t, RATIOS, split_rng(42, "random")),
        "block": lambda t: assign_blocks(t, RATIOS, split_rng(42, "block")),
        f"region --cell {cell}": lambda t: assign_regions(
            t, RATIOS, split_rng(42, "region"), cell, 2
        ),
        f"region --cell {cell} --no-val-test-buffer": lambda t: assign_regions(
            t, RATIOS, split_rng(42, "region"), cell, 2, apart=False
        ),
    }


def time_table(name: str, table: pd.DataFrame, cell: int, repeat: int) -> list[dict[str, Any]]:
    rows = []
    for strategy, assign in strategies(cell).items():
        t_assign, labels = best_of(repeat, partial(assign, table))
        t_leak, report = best_of(repeat, partial(leakage_report, table, labels))
        counts = labels.value_counts()
        row: dict[str, Any] = {
            "table": name, "samples": len(table), "strategy": strategy,
            "assign_s": t_assign, "leakage_s": t_leak,
            "counts": {k: int(counts.get(k, 0)) for k in ("train", "val", "test", "excluded")},
            "excluded_share": float(counts.get("excluded", 0)) / len(table),
        }  # fmt: skip
        for pair, r in report.items():
            row[f"{pair}_overlap"] = r["footprint_overlap_share"]
            row[f"{pair}_tile"] = r["shared_tile_share"]
        rows.append(row)
        c = row["counts"]
        pairs = "  ".join(
            f"{p.replace('_vs_', '/')} {100 * row[f'{p}_overlap']:5.1f}% "
            f"{100 * row[f'{p}_tile']:5.1f}%"
            for p in report
        )
        print(
            f"{name:<12} {len(table):>7,} {strategy:<24} assign {t_assign:6.3f} s   leakage "
            f"{t_leak:6.3f} s   train/val/test/excluded {c['train']:,}/{c['val']:,}/"
            f"{c['test']:,}/{c['excluded']:,} ({100 * row['excluded_share']:.1f}% excluded)   "
            f"footprint, tile: {pairs}"
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, default=Path("/tmp/b90k"))
    parser.add_argument("--synthetic", type=int, default=90_000, help="0 to skip")
    parser.add_argument("--cell", type=int, default=5, help="region cell for the timings")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    results: dict[str, Any] = {"cpus": os.cpu_count(), "rows": []}
    print(f"{os.cpu_count()} CPUs; fastest of {args.repeat} runs")

    meta = args.dataset / "metadata.csv"
    if meta.is_file() and (args.dataset / "manifest.json").is_file():
        t_read, raw = best_of(
            args.repeat, lambda: pd.read_csv(meta, dtype=str, keep_default_na=False)
        )
        t_poses, table = best_of(args.repeat, lambda: pose_table(raw))
        print(f"read {meta}: {len(raw):,} rows in {t_read:.2f} s (+ {t_poses:.2f} s typing)")
        results["read_s"] = t_read + t_poses
        results["rows"] += time_table(args.dataset.name, table, args.cell, args.repeat)
        with tempfile.TemporaryDirectory() as tmp:
            scratch = Path(tmp) / "ds"
            scratch.mkdir()
            for name in ("manifest.json", "metadata.csv"):
                shutil.copy2(args.dataset / name, scratch / name)
            for strategy, cell in (("random", None), ("region", args.cell)):
                t0 = time.perf_counter()
                split_dataset(scratch, strategy=strategy, cell=cell)
                wall = time.perf_counter() - t0
                results[f"split_dataset_{strategy}_s"] = wall
                print(f"split_dataset({strategy}) end to end, files written: {wall:.2f} s")
    else:
        print(f"no built dataset at {args.dataset}; skipping it")

    if args.synthetic:
        t_gen, table = best_of(1, lambda: synthetic_poses(args.synthetic))
        print(f"synthetic poses: {len(table):,} in {t_gen:.2f} s")
        results["rows"] += time_table("synthetic", table, args.cell, args.repeat)

    worst = max((r["assign_s"] + r["leakage_s"] for r in results["rows"]), default=0.0)
    print(f"slowest assign + leakage: {worst:.2f} s (target < 30 s for 90,000 samples): "
          f"{'PASS' if worst < 30 else 'FAIL'}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
