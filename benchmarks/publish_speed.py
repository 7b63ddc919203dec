"""Time staging a dataset for the Hugging Face Hub (``bearing-data publish --dry-run``).

Usage (from the repository root, package and the publish extra installed)::

    python benchmarks/publish_speed.py                        # /tmp/b90k, random 7:2:1 split
    python benchmarks/publish_speed.py --dataset demo-dataset --split none --validate
    python benchmarks/publish_speed.py --workers 1 2          # one staging per worker count

The dataset is never modified: a scratch copy holds ``manifest.json``, the tables and (with
``--split random``) a random split made by ``bearing_data.splits.split_dataset``, while
``sat/``, ``tiles/``, ``cities/`` (and ``uav/`` when present) are symbolic links to the
original. Staging (:func:`bearing_data.publishing.stage_hub_folder`: read every image and
per-sample JSON, write Parquet shards, the tiles config and the card) is timed on that copy
into a scratch folder under ``--workdir``, which is deleted afterwards unless ``--keep``.
``--validate`` also times the validation ``publish`` runs first, on the original dataset.

Prints rows/s (sample rows of every view over the staging time), the staged file count and
size, shards per config and split, and peak RSS. ``--workers N [N ...]`` stages once per
worker count (each into its own scratch folder, removed after it is hashed), prints rows/s
for each, and checks that every run staged the same bytes. ``--scheduler dask`` runs the
units on a local Dask cluster of that many workers.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bearing_data.parallel import Scheduler
from bearing_data.publishing import (
    DEFAULT_MAX_SHARD_MB,
    FORMATS,
    TILE_MODES,
    PublishOptions,
    PublishReport,
    stage_hub_folder,
    validation_summary,
)

LINKED = ("sat", "tiles", "cities", "uav", "weather", "query")
COPIED = ("manifest.json", "metadata.csv", "tiles.csv", "blocks.csv")


def scratch_copy(dataset: Path, into: Path, split: str, seed: int) -> Path:
    """A copy of ``dataset``'s tables with its image folders hard-linked (publish refuses a
    symbolic link out of the dataset, so the scratch copy cannot point at the original), split
    if asked. ``--workdir`` must be on the dataset's file system."""
    root = into / dataset.resolve().name
    root.mkdir(parents=True)
    for name in COPIED:
        if (dataset / name).is_file():
            shutil.copy2(dataset / name, root / name)
    for name in LINKED:
        if (dataset / name).is_dir():
            shutil.copytree(dataset / name, root / name, copy_function=os.link)
    if split == "random":
        from bearing_data.splits import split_dataset

        split_dataset(root, strategy="random", seed=seed)
    return root


def size_text(n: int) -> str:
    return f"{n / 1e9:.2f} GB" if n >= 1e9 else f"{n / 1e6:.1f} MB"


def tree_digest(out: Path) -> dict[str, str]:
    """sha256 of every staged file (the staging marker included), by relative path."""
    digests = {}
    for p in sorted(out.rglob("*")):
        if p.is_file():
            h = hashlib.sha256()
            with p.open("rb") as fh:
                while chunk := fh.read(1 << 20):
                    h.update(chunk)
            digests[p.relative_to(out).as_posix()] = h.hexdigest()
    return digests


def stage_once(
    root: Path, out: Path, args: argparse.Namespace, workers: int
) -> tuple[PublishReport, float, float]:
    """Stage ``root`` into ``out`` with ``workers`` workers: the report, wall and CPU
    seconds (this process only: worker processes are not counted)."""
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    options = PublishOptions(
        "benchmark/publish-speed",
        fmt=args.fmt,
        tiles=args.tiles,
        max_shard_mb=args.max_shard_mb,
        scheduler=Scheduler(workers=workers, kind=args.scheduler),
    )
    report = stage_hub_folder(root, out, options)
    return report, time.perf_counter() - t0, time.process_time() - cpu0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", type=Path, default=Path("/tmp/b90k"))
    parser.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()))
    parser.add_argument("--split", choices=("random", "none"), default="random")
    parser.add_argument("--seed", type=int, default=42)
    parser.add_argument("--format", dest="fmt", choices=FORMATS, default=FORMATS[0])
    parser.add_argument("--tiles", choices=TILE_MODES, default=TILE_MODES[0])
    parser.add_argument("--max-shard-mb", type=float, default=DEFAULT_MAX_SHARD_MB)
    parser.add_argument("--validate", action="store_true", help="time validation too")
    parser.add_argument("--keep", action="store_true", help="keep the staged folder")
    parser.add_argument(
        "--workers",
        type=int,
        nargs="+",
        default=[1],
        help="worker counts to stage with, one run each (0: all cores)",
    )
    parser.add_argument("--scheduler", choices=("local", "dask"), default="local")
    args = parser.parse_args(argv)
    if not (args.dataset / "manifest.json").is_file():
        print(f"no dataset at {args.dataset}: build one first, e.g.", file=sys.stderr)
        print(
            "  python benchmarks/recipe_build.py recipes/bearing-uav-90k.yaml --out /tmp/b90k",
            file=sys.stderr,
        )
        return 1
    scratch = Path(tempfile.mkdtemp(prefix="publish-speed-", dir=args.workdir))
    try:
        if args.validate:
            t0 = time.perf_counter()
            passed, problems, _ = validation_summary(args.dataset)
            print(
                f"validation: {'passed' if passed else f'{problems} problem(s)'} in "
                f"{time.perf_counter() - t0:.1f} s"
            )
        t0 = time.perf_counter()
        root = scratch_copy(args.dataset, scratch / "src", args.split, args.seed)
        print(f"scratch copy ({args.split} split): {time.perf_counter() - t0:.1f} s")
        digests: list[dict[str, str]] = []
        for run, workers in enumerate(args.workers):
            out = scratch / f"hub-{run}-w{workers}"
            report, wall, cpu = stage_once(root, out, args, workers)
            print(
                f"workers {workers} ({args.scheduler}): staged {report.rows:,} sample rows in "
                f"{wall:.1f} s: {report.rows / wall:,.0f} rows/s (parent cpu/wall {cpu / wall:.2f})"
            )
            if run == 0:
                print(f"files: {report.file_count:,}, {size_text(report.total_bytes)}")
                for part in report.parts:
                    print(
                        f"  {part.config}/{part.split}: {part.rows:,} rows in "
                        f"{len(part.files)} file(s)"
                    )
                largest = max((out / f).stat().st_size for p in report.parts for f in p.files)
                print(f"largest file: {size_text(largest)}")
            if len(args.workers) > 1:
                digests.append(tree_digest(out))
            if args.keep:
                print(f"kept {out}")
            else:
                shutil.rmtree(out, ignore_errors=True)
        if len(digests) > 1:
            same = all(d == digests[0] for d in digests)
            print(f"identical bytes for workers {args.workers}: {'yes' if same else 'NO'}")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"peak RSS: {peak:,.0f} MB (largest worker process: {child:,.0f} MB)")
    finally:
        if not args.keep:
            shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
