"""Wall time of ``generate_city`` (default: 4096 px at 0.25 m/px, seeds 0, 1, 2).

Run from the repository root: ``python benchmarks/synth_speed.py [--size N] [--gsd G]
[--repeat R]``; prints one line per seed and a summary (the target is < 12 s per city).
"""

from __future__ import annotations

import argparse
import statistics
import time

from bearing_data.sources.synth import generate_city


def main() -> None:
    """Time one city per seed and print per-seed and summary timings."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=4096, help="image width/height in pixels")
    parser.add_argument("--gsd", type=float, default=0.25, help="metres per pixel")
    parser.add_argument("--repeat", type=int, default=3, help="number of seeds (0, 1, ...)")
    args = parser.parse_args()
    times = []
    for seed in range(args.repeat):
        start = time.perf_counter()
        city = generate_city(args.size, args.gsd, seed)
        elapsed = time.perf_counter() - start
        times.append(elapsed)
        print(f"seed {seed}: {elapsed:.2f} s  rgb {city.rgb.shape}  dsm max {city.dsm.max():.1f} m")
    print(
        f"size {args.size} gsd {args.gsd}: mean {statistics.mean(times):.2f} s, "
        f"min {min(times):.2f} s, max {max(times):.2f} s over {len(times)} seeds"
    )


if __name__ == "__main__":
    main()
