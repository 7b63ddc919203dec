"""Build a recipe end to end, validate the result, and print counts, time and peak memory.

Usage (from the repository root, package installed)::

    python benchmarks/recipe_build.py recipes/bearing-uav-90k.yaml --out /tmp/b90k
    python benchmarks/recipe_build.py recipes/demo.yaml --out /tmp/demo --overwrite

The build runs in this process (as ``bearing-data build``); city synthesis is included in the
wall time. Validation runs every check of ``bearing-data validate`` (``check_dataset``).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

from bearing_data.build import build
from bearing_data.recipes import load_recipe
from bearing_data.validation import check_dataset


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recipe", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()

    t0 = time.perf_counter()
    report = build(load_recipe(args.recipe), args.out, overwrite=args.overwrite)
    build_s = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    t1 = time.perf_counter()
    validation = check_dataset(args.out, max_errors=20)
    validate_s = time.perf_counter() - t1
    manifest = json.loads((args.out / "manifest.json").read_text())
    n_json = sum(1 for _ in args.out.glob("sat/*/*/*.json"))

    print(f"recipe            : {args.recipe}")
    print(f"cities            : {len(report.cities)}")
    print(f"tiles / blocks    : {report.tiles} / {report.blocks}")
    print(f"samples           : {report.samples} ({n_json} sample JSON files)")
    print(f"manifest files    : {len(manifest['files'])}")
    print(f"build wall time   : {build_s:.1f} s ({report.samples / build_s:.0f} samples/s)")
    print(f"peak RSS          : {peak_mb:.0f} MB")
    print(f"validation        : {validation.total} findings in {validate_s:.1f} s")
    for finding in validation.findings:
        print(f"  {finding.message}")
    return 0 if validation.ok else 1


if __name__ == "__main__":
    sys.exit(main())
