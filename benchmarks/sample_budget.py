"""What the sample step spends beyond its floor, one thread, piece by piece, against what issue
19's target allows (the step at >= 85 % of the floor's rate leaves 17.6 % of the floor's time).

Usage::

    python benchmarks/sample_budget.py [--size 4096] [--blocks 20] [--repeat 3]
        [--workdir DIR] [--json OUT]

In this one process, OpenCV on one thread, every figure in CPU microseconds per sample (the
process's CPU clock, so other jobs on the machine move it little):

1. **real** -- ``build.sample_dataset`` on one thread over a tiled synthetic city (as
   ``build_throughput.py``'s one-thread real step; the fastest of ``--repeat`` runs).
2. **floor** -- the patch warp and the JPEG encode alone on the poses of ``--blocks`` blocks of
   that run, spread over the city (``build_throughput.run_floor``; the fastest run).
3. **files** -- the very files those blocks' samples wrote (each sample's JPEG and JSON, read
   back), written again by the sample step's own writer (``io.staging.stage_files``, which
   also hashes them) into a fresh folder on the same disk. (The kernel's share of it is in
   ``--json``; the kernel's user/system split is sampled at clock ticks, so only the total
   is printed.)
4. **sha256** -- ``io.codecs.sha256_hex`` (the writer's hash) of the same bytes alone;
   "files" less this is the file creation.

Then: the allowance (floor x (1 / 0.85 - 1)), what file creation and sha256 take of it, and
what is left of the real step beyond floor, files and hashes (the per-sample Python: pose
geometry, records, JSON and CSV text, journal). Files go to a temporary folder inside
``--workdir`` (default: the system's): put it on the disk whose cost you want to count.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_throughput import (
    CITY_ID,
    TARGET_FLOOR_SHARE,
    block_warps,
    cv2_threads,
    kernel_cpu,
    make_tiled,
    run_floor,
    run_real,
    settle,
    spread,
)

from bearing_data import layout
from bearing_data.dataset import load_dataset_city
from bearing_data.io.codecs import sha256_hex
from bearing_data.io.staging import stage_files


def sample_files(dataset: Path, rows: pd.DataFrame) -> list[list[tuple[str, bytes]]]:
    """Per block of ``rows``: its samples' files (image, then JSON) as the step wrote them."""
    out = []
    for _, b in rows.groupby(["block_y", "block_x"], sort=True):
        files = []
        for r in b.itertuples():
            for rel in (str(r.target_path), str(r.json_path)):
                files.append((rel, (dataset / rel).read_bytes()))
        out.append(files)
    return out


def time_writes(blocks: list[list[tuple[str, bytes]]], folder: Path) -> tuple[float, float]:
    """CPU and kernel CPU seconds of writing every block's files with the step's writer
    (one call per block, as a block unit makes), into a fresh ``folder``."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    settle()
    c0, k0 = time.process_time(), kernel_cpu()
    for files in blocks:
        stage_files(folder, files)
    return time.process_time() - c0, kernel_cpu() - k0


def time_hashes(blocks: list[list[tuple[str, bytes]]]) -> float:
    """CPU seconds of the sha256 of every file's bytes, as the step's writer takes it."""
    c0 = time.process_time()
    for files in blocks:
        for _, data in files:
            sha256_hex(data)
    return time.process_time() - c0


def budget(us: dict[str, float]) -> list[str]:
    """The printed lines, from CPU microseconds per sample."""
    allowance = us["floor"] * (1.0 / TARGET_FLOOR_SHARE - 1.0)
    beyond = us["real"] - us["floor"]
    create = us["files"] - us["sha256"]
    rest = beyond - us["files"]
    fixed = us["files"]  # creation + sha256
    return [
        "",
        "sample step beyond its floor, one thread (CPU us per sample)",
        f"  real sample step                     {us['real']:8.1f}",
        f"  floor: patch warp + JPEG encode      {us['floor']:8.1f}"
        f"   (real / floor on CPU: {us['floor'] / us['real']:.1%})",
        f"  beyond the floor                     {beyond:8.1f}",
        f"    file writes (2 files, less sha256) {create:8.1f}",
        f"    sha256 of the files                {us['sha256']:8.1f}",
        f"    the rest (per-sample Python, ...)  {rest:8.1f}",
        f"  allowance at {TARGET_FLOOR_SHARE:.0%} of the floor        {allowance:8.1f}",
        f"  file creation + sha256               {fixed:8.1f}   "
        f"= {fixed / allowance:.0%} of the allowance; left for the rest: "
        f"{allowance - fixed:.1f} (measured {rest:.1f})",
        "",
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--size", type=int, default=4096, help="city width and height in px")
    ap.add_argument("--blocks", type=int, default=20, help="blocks of the floor and file runs")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each; the fastest counts")
    ap.add_argument("--workdir", type=Path, default=None, help="default: system temp")
    ap.add_argument("--json", type=Path, default=None, help="save the figures here")
    args = ap.parse_args(argv)
    if min(args.size, args.blocks, args.repeat) <= 0:
        ap.error("--size, --blocks and --repeat must be positive")
    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bearing-budget-", dir=args.workdir))
    runs: dict[str, list[float]] = {}
    writes: list[tuple[float, float]] = []  # (CPU, kernel CPU) per sample of each file run
    try:
        print(f"tiling a {args.size}x{args.size} synthetic city (not timed) ...", flush=True)
        tiled, real_dir = tmp / "tiled", tmp / "real"
        make_tiled(tiled, args.size, 100, 0, 95)
        image = load_dataset_city(tiled, CITY_ID, with_dsm=False)[0].bgr
        for r in range(args.repeat):
            print(f"[{r + 1}/{args.repeat}] real sample step, 1 thread ...", flush=True)
            real = run_real(tiled, real_dir, 1, 100, 0)
            runs.setdefault("real", []).append(real.cpu_seconds / real.samples)
        meta = pd.read_csv(real_dir / layout.METADATA)
        keys = spread(meta[["block_y", "block_x"]].drop_duplicates(), args.blocks)
        rows = meta.merge(keys, on=["block_y", "block_x"])
        warps = block_warps(image, rows)
        files = sample_files(real_dir, rows)
        n = len(rows)
        for r in range(args.repeat):
            print(f"[{r + 1}/{args.repeat}] floor, file writes, sha256 ...", flush=True)
            settle()
            floor = run_floor(warps, int(rows["patch_size"].iloc[0]), 95, 1)[0]
            runs.setdefault("floor", []).append(floor.cpu_seconds / floor.samples)
            with cv2_threads(1):
                cpu, kernel = time_writes(files, tmp / "writes")
            writes.append((cpu / n, kernel / n))
            runs.setdefault("sha256", []).append(time_hashes(files) / n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    us = {k: min(v) * 1e6 for k, v in runs.items()}
    files_cpu, files_kernel = min(writes)  # the kernel part of the fastest file run
    us["files"], us["kernel"] = files_cpu * 1e6, files_kernel * 1e6
    runs["files"], runs["kernel"] = [w[0] for w in writes], [w[1] for w in writes]
    print(f"{n} samples in {args.blocks} blocks; files in {args.workdir or tempfile.gettempdir()}")
    print("\n".join(budget(us)))
    if args.json is not None:
        args.json.write_text(json.dumps({"us_per_sample": us, "runs_s_per_sample": runs,
                                         "samples": n}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
