"""How the ``sample`` step stages ``metadata.csv``: the cities' CSV lines joined (what it does
when no other city's rows are kept, as ``build`` does) against the table merge (every row
parsed back into a table, merged with the staged table, sorted and written again: what it does
when other cities' rows stay, and what it did always before 5d0fc7b).

Tiles a synthetic city (``--size`` px, not timed), then runs one real ``sample`` step on one
thread; at its metadata step, on the same city rows and the same stage, both ways run in turn
``--rounds`` times each (CPU seconds of this process), the joined lines last so that the step
commits what it writes. Prints the median and the fastest of each, per city and per sample.

    python benchmarks/sample_merge.py                 # 4096 px city, 22,500 samples
    python benchmarks/sample_merge.py --size 2048 --rounds 9
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data import layout
from bearing_data.build import pipeline, sample_dataset, tile_into
from bearing_data.parallel import Scheduler
from bearing_data.recipes import CitySpec, Recipe, SamplingOptions, SyntheticSpec

CENTER = (139.6929, 35.6709)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=4096, help="city side, px")
    ap.add_argument("--per-block", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=7, help="runs of each way")
    args = ap.parse_args()
    lines_way = pipeline._merge_samples
    times: dict[str, list[float]] = {"table merge": [], "joined lines": []}
    samples = 0

    def both(stage: Any, recipe: Recipe, rows: dict[str, Any]) -> tuple[int, tuple[str, ...]]:
        nonlocal samples
        samples = sum(r.n for r in rows.values())
        for _ in range(args.rounds):
            for name in times:
                c0 = time.process_time()
                if name == "table merge":  # the path that keeps other cities' rows
                    out = pipeline._merge_table(stage, rows)
                else:
                    out = lines_way(stage, recipe, rows)
                times[name].append(time.process_time() - c0)
                if name == "table merge":  # the next run finds the stage as the step left it
                    stage.current(layout.METADATA).unlink()
        return out

    tmp = Path(tempfile.mkdtemp(prefix="bearing-merge-"))
    try:
        recipe = Recipe(
            name="sample-merge",
            cities=(CitySpec("mrg1", synthetic=SyntheticSpec(1, args.size, 0.25, CENTER)),),
            seed=0,
            sampling=SamplingOptions(per_block=args.per_block),
        )
        print(f"tiling a {args.size} px synthetic city (not timed) ...", flush=True)
        tile_into(recipe, tmp / "ds")
        print("sampling it on one thread; both ways at its metadata step ...", flush=True)
        pipeline._merge_samples = both  # type: ignore[assignment]
        try:
            sample_dataset(tmp / "ds", scheduler=Scheduler(workers=1, threads=1))
        finally:
            pipeline._merge_samples = lines_way  # type: ignore[assignment]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"metadata.csv of {samples:,} samples, {args.rounds} runs each, alternating (CPU s):")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"  {name:<13} median {1000 * med:8.1f} ms (fastest {1000 * min(ts):8.1f} ms), "
              f"{1e6 * med / max(samples, 1):6.1f} us per sample")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
