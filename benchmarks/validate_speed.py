"""Time ``bearing-data validate`` on a built dataset, without and with ``--deep``.

Usage (from the repository root, package installed)::

    python benchmarks/validate_speed.py                       # /tmp/b90k, built first if missing
    python benchmarks/validate_speed.py --dataset demo-dataset --threads 2 --json out.json

The default dataset is the Bearing-UAV-90K layout at ``/tmp/b90k``; when it is missing it is
built from ``recipes/bearing-uav-90k.yaml`` first (about 2 minutes), as
``benchmarks/recipe_build.py`` does. Each mode runs ``--repeat`` times; the fastest run is
reported with the files and bytes read and the findings. Every file is read once per run, so
the first run after a build or reboot also measures the disk; later runs read the page cache.
The target is under 120 s without ``--deep``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from bearing_data.build import build
from bearing_data.recipes import load_recipe
from bearing_data.validation import ValidationReport, check_dataset

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 120.0


def _run(root: Path, deep: bool, threads: int | None, repeat: int) -> list[ValidationReport]:
    return [check_dataset(root, deep=deep, threads=threads) for _ in range(repeat)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, default=Path("/tmp/b90k"))
    parser.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    parser.add_argument("--threads", type=int, default=None, help="default: up to 4")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--no-deep", action="store_true", help="skip the --deep run")
    parser.add_argument("--json", type=Path, default=None, help="write the timings here")
    args = parser.parse_args()

    if not (args.dataset / "manifest.json").is_file():
        print(f"building {args.recipe} into {args.dataset} ...", flush=True)
        t0 = time.perf_counter()
        build(load_recipe(args.recipe), args.dataset)
        print(f"built in {time.perf_counter() - t0:.1f} s", flush=True)

    results: dict[str, object] = {"dataset": str(args.dataset), "cpus": os.cpu_count()}
    ok = True
    for deep in (False, True) if not args.no_deep else (False,):
        runs = _run(args.dataset, deep, args.threads, args.repeat)
        best = min(runs, key=lambda r: r.seconds)
        gb = best.stats.get("bytes", 0) / 1e9
        mode = "--deep" if deep else "default"
        print(f"validate ({mode:7}) : {best.seconds:6.1f} s  (runs: "
              f"{', '.join(f'{r.seconds:.1f}' for r in runs)})")  # fmt: skip
        print(f"  files / samples : {best.stats.get('files', 0)} / {best.stats.get('samples', 0)}")
        print(f"  read            : {gb:.2f} GB ({gb / best.seconds:.2f} GB/s)")
        print(f"  findings        : {best.total}")
        for f in best.findings:
            print(f"    {f.message}")
        if not deep:
            verdict = "PASS" if best.seconds < TARGET_S else "FAIL"
            print(f"  target          : < {TARGET_S:.0f} s without --deep: {verdict}")
            ok &= best.seconds < TARGET_S
        ok &= best.ok
        results[mode] = {
            "seconds": [r.seconds for r in runs],
            "files": best.stats.get("files", 0),
            "bytes": best.stats.get("bytes", 0),
            "findings": best.total,
        }
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
