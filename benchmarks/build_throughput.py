"""Throughput of the ``sample`` step: bearing_data's patch warp against the reference rotation.

Usage::

    python benchmarks/build_throughput.py [--size 4096] [--per-block 100]
        [--reference-samples 100] [--encode-samples 2000] [--workdir DIR] [--json OUT]
        [--seed 0] [--quality 95] [--repeat 3] [--keep]
    python benchmarks/build_throughput.py --full [--recipe recipes/bearing-uav-90k.yaml]
        [--cities-from DATASET] [--workdir DIR] [--json OUT] [--no-dask]

``--full`` builds the four-city 90k recipe from existing city images with 1 worker, 2 workers
and Dask (2 local workers) and prints wall time, samples/s, peak memory and the scaling; see
``benchmarks/full_build.py``. Without it, everything runs in this one process:

1. A synthetic city (``--size`` px, 0.25 m/px) is tiled into a dataset by
   ``build.tile_into``. Not timed.
2. **real** -- the ``sample`` step itself: ``build.sample_dataset`` (what ``bearing-data
   sample DATASET --workers 1`` runs) on a fresh copy of that dataset: every block's poses,
   patches, JPEGs and JSON written and journaled, ``metadata.csv``, the manifest and the
   commit. Run twice: with the block units on one thread each per core (the default for one
   worker, ``Scheduler.lanes``) and on one thread (``Scheduler(threads=1)``). The targets are
   judged on the default.
3. **reference** -- the reference code's way (CONVENTIONS.md section 3), on
   ``--reference-samples`` poses of the real run: per sample, rotate the whole city with
   ``cv2.getRotationMatrix2D`` about the integer-truncated centre and ``cv2.warpAffine``
   (dsize = full image, OpenCV's default threads), crop 256x256, JPEG-encode, write it plus the
   same JSON. Slow, so the rate is extrapolated from these samples.
4. **encode-only** -- ``output.encode_image`` on the patches of ``--encode-samples`` poses of
   the real run, extracted beforehand (same encoder and quality, nothing written): the floor
   any sample step has to pay.
5. The table of rates and the issue's targets (>= 500 samples/s, >= 100x the reference,
   >= 40 % of encode-only), each marked PASS or FAIL.

Each measurement runs ``--repeat`` times and the fastest run is reported (the machine may be
shared); ``--json OUT`` saves the results, every run's rate included. Files go to a temporary
folder (inside ``--workdir`` when given: put it on the disk whose speed you want to count),
removed at the end unless ``--keep``. Runs from a checkout without installing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

# Run from a checkout without installing: put the repository root first on the path.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data import layout
from bearing_data.build import sample_dataset, tile_into
from bearing_data.build.rendering import extract_patch
from bearing_data.dataset import load_dataset_city
from bearing_data.io.codecs import encode_image, json_bytes
from bearing_data.parallel import Scheduler
from bearing_data.recipes import CitySpec, OutputOptions, Recipe, SamplingOptions, SyntheticSpec

CITY_ID = "bnch"
GSD = 0.25
CENTER = (139.6929, 35.6709)

#: The issue's per-process targets.
TARGET_RATE = 500.0
TARGET_SPEEDUP = 100.0
TARGET_ENCODE_SHARE = 0.40

Patch = NDArray[np.uint8]


@dataclass
class Timing:
    """Samples done, wall seconds and process CPU seconds (all threads) of one measurement."""

    samples: int
    seconds: float
    cpu_seconds: float
    parts: dict[str, float] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else math.inf


# --------------------------------------------------------------------------- setup


def make_tiled(root: Path, size: int, per_block: int, seed: int, quality: int) -> Recipe:
    """A dataset with one tiled synthetic city and no samples yet (not timed)."""
    recipe = Recipe(
        name="build-throughput",
        cities=(CitySpec(CITY_ID, synthetic=SyntheticSpec(seed, size, GSD, CENTER)),),
        seed=seed,
        sampling=SamplingOptions(per_block=per_block),
        output=OutputOptions(jpeg_quality=quality),
    )
    tile_into(recipe, root)
    return recipe


def settle() -> None:
    """Flush the page cache's dirty pages and pause, so the kernel's write-back of one
    measurement's files (hundreds of MB) does not run during, and slow, the next one."""
    os.sync()
    time.sleep(1.0)


def spread(rows: pd.DataFrame, n: int) -> pd.DataFrame:
    """``n`` rows spread evenly over the table (all of them when ``n`` is larger)."""
    if n >= len(rows):
        return rows
    return rows.iloc[np.linspace(0, len(rows) - 1, n).round().astype(int)]


# --------------------------------------------------------------------------- measurements


def run_real(tiled: Path, out: Path, threads: int, per_block: int, seed: int) -> Timing:
    """Time ``sample_dataset`` on a fresh copy of the tiled dataset (the copy is not timed)."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(tiled, out)
    settle()
    c0 = time.process_time()
    t0 = time.perf_counter()
    report = sample_dataset(
        out, per_block=per_block, seed=seed, scheduler=Scheduler(workers=1, threads=threads)
    )
    seconds = time.perf_counter() - t0
    return Timing(report.samples, seconds, time.process_time() - c0)


def reference_patch(image: Patch, u: float, v: float, heading_deg: float, size: int) -> Patch:
    """The reference code's patch: rotate the whole image about (int(u), int(v)), then crop."""
    cu, cv_ = int(u), int(v)
    theta = (360.0 - heading_deg) % 360.0
    # "The map rotated clockwise by theta"; OpenCV's positive angle is counter-clockwise.
    m = cv2.getRotationMatrix2D((float(cu), float(cv_)), -theta, 1.0)
    h, w = image.shape[:2]
    rotated = cv2.warpAffine(image, m, (w, h))
    half = size // 2
    x0, y0 = cu - half, cv_ - half
    if x0 >= 0 and y0 >= 0 and x0 + size <= w and y0 + size <= h:
        return np.ascontiguousarray(rotated[y0 : y0 + size, x0 : x0 + size])
    out = np.zeros((size, size, image.shape[2]), dtype=np.uint8)
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + size, w), min(y0 + size, h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = rotated[sy0:sy1, sx0:sx1]
    return out


def run_reference(
    image: Patch, dataset: Path, rows: pd.DataFrame, out_dir: Path, quality: int
) -> tuple[Timing, float]:
    """Time the reference way on ``rows``' poses; also the mean |difference| to our patches."""
    size = int(rows["patch_size"].iloc[0])
    records = {
        r.json_path: json.loads((dataset / r.json_path).read_text()) for r in rows.itertuples()
    }
    t_warp = 0.0
    patches: list[Patch] = []
    c0 = time.process_time()
    t0 = time.perf_counter()
    for r in rows.itertuples():
        a = time.perf_counter()
        patch = reference_patch(image, r.u, r.v, r.heading_deg, size)
        t_warp += time.perf_counter() - a
        target = out_dir / r.json_path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.with_suffix(".jpg").write_bytes(encode_image(patch, "jpg", quality, bgr=True))
        target.write_bytes(json_bytes(records[r.json_path]))  # the same writer as ours
        patches.append(patch)
    seconds = time.perf_counter() - t0
    timing = Timing(len(rows), seconds, time.process_time() - c0, {"whole-image warp": t_warp})
    diffs = [
        np.abs(
            ref.astype(np.int16)
            - extract_patch(image, r.u, r.v, r.heading_deg, size).astype(np.int16)
        ).mean()
        for ref, r in zip(patches, rows.itertuples(), strict=True)
    ]
    return timing, float(np.mean(diffs))


def run_encode_only(image: Patch, rows: pd.DataFrame, quality: int) -> tuple[Timing, float, float]:
    """Time ``encode_image`` alone on ``rows``' patches, extracted beforehand.

    Returns the encode timing, the seconds per patch of the extraction on its own (the patch
    warp, for the warp-only comparison) and the mean encoded size in bytes.
    """
    size = int(rows["patch_size"].iloc[0])
    t0 = time.perf_counter()
    patches = [extract_patch(image, r.u, r.v, r.heading_deg, size) for r in rows.itertuples()]
    warp = (time.perf_counter() - t0) / len(patches)
    c0 = time.process_time()
    t0 = time.perf_counter()
    n_bytes = sum(len(encode_image(p, "jpg", quality, bgr=True)) for p in patches)
    seconds = time.perf_counter() - t0
    return Timing(len(patches), seconds, time.process_time() - c0), warp, n_bytes / len(patches)


# --------------------------------------------------------------------------- report


def target(name: str, value: str, ok: bool) -> str:
    """One target line: name, measured value, PASS or FAIL."""
    return f"    {name:<32}{value:>12}   {'PASS' if ok else 'FAIL'}"


def report(results: dict[str, Any]) -> str:
    """The printed table."""
    real, single = results["real"], results["real_one_thread"]
    ref, enc = results["reference"], results["encode_only"]
    speedup, share = results["speedup"], results["encode_share"]
    whole_ms = results["whole_image_warp_seconds"] * 1e3
    patch_us = results["patch_warp_seconds"] * 1e6
    lines = [
        "",
        "bearing_data sample-step throughput (one process)",
        f"  city      : {results['size']}x{results['size']} px synthetic, "
        f"{results['blocks']} blocks x {results['per_block']} per block",
        f"  samples   : patch {results['patch_size']} px, jpg q{results['quality']}, "
        f"files in {results['workdir']}",
        f"  machine   : {results['machine']}, cv2 {cv2.__version__} "
        f"({results['cv2_threads']} thread(s) by default), 1-min load "
        f"{results['load_average_1min']:.2f}",
        f"  timing    : fastest of {results['repeat']} run(s) of each measurement "
        f"(all rates in --json)",
        "",
        f"  {'measurement':<48}{'samples':>8}{'seconds':>10}{'samples/s':>12}{'cpu/wall':>10}",
        f"  {'-' * 88}",
    ]

    def line(name: str, t: dict[str, Any]) -> str:
        util = t["cpu_seconds"] / t["seconds"] if t["seconds"] > 0 else 0.0
        return f"  {name:<48}{t['samples']:>8}{t['seconds']:>10.3f}{t['rate']:>12.1f}{util:>10.2f}"

    lines.append(line(f"real sample step ({results['lanes']} lanes, the default)", real))
    lines.append(line("real sample step (Scheduler(threads=1))", single))
    lines.append(line("reference (rotate whole city, crop, write)", ref))
    lines.append(
        f"  {'    whole-image warp':<48}{'':>8}"
        f"{ref['parts']['whole-image warp']:>10.3f}{'':>12}"
        f"{ref['parts']['whole-image warp'] / ref['seconds']:>9.0%} "
    )
    lines.append(line("encode-only (encode_image, no writes)", enc))
    lines += [
        f"  {'-' * 88}",
        f"  speed-up real / reference       : {speedup:10.1f}x "
        f"(one thread: {results['speedup_one_thread']:.1f}x)",
        f"  real as share of encode-only    : {share:10.1%} "
        f"(one thread: {results['encode_share_one_thread']:.1%})",
        f"  mean JPEG size                  : {results['mean_jpeg_bytes'] / 1024:10.1f} KiB",
        f"  warp alone: whole image / patch : {whole_ms:10.2f} ms / {patch_us:.0f} us "
        f"= {whole_ms * 1e3 / patch_us:.0f}x (not a target)",
        f"  mean |reference - real| patch   : {results['reference_mean_abs_diff']:10.2f} "
        "(0-255; integer centre vs sub-pixel)",
        "",
        "  targets (per process, default lanes)",
        target(
            f"real >= {TARGET_RATE:.0f} samples/s",
            f"{real['rate']:.1f}",
            real["rate"] >= TARGET_RATE,
        ),
        target(f"speed-up >= {TARGET_SPEEDUP:.0f}x", f"{speedup:.1f}x", speedup >= TARGET_SPEEDUP),
        target(
            f"real >= {TARGET_ENCODE_SHARE:.0%} of encode-only",
            f"{share:.1%}",
            share >= TARGET_ENCODE_SHARE,
        ),
        "",
    ]
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--size", type=int, default=4096, help="city width and height in px")
    ap.add_argument("--per-block", type=int, default=100, help="samples per block")
    ap.add_argument(
        "--reference-samples",
        type=int,
        default=100,
        help="samples run the reference way (slow; its cost depends on the pose, so not few)",
    )
    ap.add_argument(
        "--encode-samples", type=int, default=2000, help="patches in the encode-only run"
    )
    ap.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="folder for the temporary datasets (default: system temp)",
    )
    ap.add_argument("--json", type=Path, default=None, help="save the results to this file")
    ap.add_argument("--seed", type=int, default=0, help="city and pose seed")
    ap.add_argument("--quality", type=int, default=95, help="JPEG quality")
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs of each measurement; the fastest is reported"
    )
    ap.add_argument("--keep", action="store_true", help="keep the written files")
    args = ap.parse_args(argv)
    for name in ("size", "per_block", "reference_samples", "encode_samples", "repeat"):
        if getattr(args, name) <= 0:
            ap.error(f"--{name.replace('_', '-')} must be positive")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--full" in argv:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from full_build import main as full_main

        return full_main([a for a in argv if a != "--full"])
    args = parse_args(argv)
    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bearing-bench-", dir=args.workdir))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cv2_threads = cv2.getNumThreads()
    try:
        print(f"tiling a {args.size}x{args.size} synthetic city (not timed) ...", flush=True)
        tiled = tmp / "tiled"
        make_tiled(tiled, args.size, args.per_block, args.seed, args.quality)
        image = load_dataset_city(tiled, CITY_ID, with_dsm=False)[0].bgr
        reals: list[Timing] = []
        singles: list[Timing] = []
        refs: list[Timing] = []
        encs: list[Timing] = []
        warps: list[float] = []
        for r in range(args.repeat):
            tag = f"[{r + 1}/{args.repeat}]"
            for threads, runs in ((0, reals), (1, singles)):
                print(f"{tag} real sample step, threads={threads or 'default'} ...", flush=True)
                runs.append(run_real(tiled, tmp / "real", threads, args.per_block, args.seed))
            meta = pd.read_csv(tmp / "real" / layout.METADATA)
            print(f"{tag} reference run: {args.reference_samples} samples ...", flush=True)
            ref_dir = tmp / "reference"
            settle()
            ref, diff = run_reference(
                image, tmp / "real", spread(meta, args.reference_samples), ref_dir, args.quality
            )
            refs.append(ref)
            shutil.rmtree(ref_dir, ignore_errors=True)
            print(f"{tag} encode-only run: {args.encode_samples} patches ...", flush=True)
            settle()
            enc, warp, mean_bytes = run_encode_only(
                image, spread(meta, args.encode_samples), args.quality
            )
            encs.append(enc)
            warps.append(warp)
    finally:
        if args.keep:
            print(f"files kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    real, single, ref, enc = (
        min(ts, key=lambda t: t.seconds) for ts in (reals, singles, refs, encs)
    )
    per_block = args.per_block
    results: dict[str, Any] = {
        "size": args.size,
        "blocks": real.samples // per_block,
        "per_block": per_block,
        "patch_size": int(meta["patch_size"].iloc[0]),
        "quality": args.quality,
        "workdir": str(args.workdir or Path(tempfile.gettempdir())),
        "cv2_threads": cv2_threads,
        "lanes": Scheduler(workers=1).lanes,
        "repeat": args.repeat,
        "load_average_1min": load,
        "all_rates": {
            "real": [t.rate for t in reals],
            "real_one_thread": [t.rate for t in singles],
            "reference": [t.rate for t in refs],
            "encode_only": [t.rate for t in encs],
        },
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}",
        "real": {**asdict(real), "rate": real.rate},
        "real_one_thread": {**asdict(single), "rate": single.rate},
        "reference": {**asdict(ref), "rate": ref.rate},
        "encode_only": {**asdict(enc), "rate": enc.rate},
        "speedup": real.rate / ref.rate,
        "speedup_one_thread": single.rate / ref.rate,
        "encode_share": real.rate / enc.rate,
        "encode_share_one_thread": single.rate / enc.rate,
        "mean_jpeg_bytes": mean_bytes,
        "patch_warp_seconds": min(warps),
        "whole_image_warp_seconds": ref.parts["whole-image warp"] / ref.samples,
        "reference_mean_abs_diff": diff,
        "targets": {
            "rate": {"target": TARGET_RATE, "pass": real.rate >= TARGET_RATE},
            "speedup": {"target": TARGET_SPEEDUP, "pass": real.rate / ref.rate >= TARGET_SPEEDUP},
            "encode_share": {
                "target": TARGET_ENCODE_SHARE,
                "pass": real.rate / enc.rate >= TARGET_ENCODE_SHARE,
            },
        },
    }
    print(report(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"results saved to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
