"""Throughput of the ``sample`` step: bearing_data's patch warp against the reference rotation
and against the floor of any sample step (the patch warp plus its JPEG encode), every ratio
with the same number of threads on both sides.

Usage::

    python benchmarks/build_throughput.py [--size 4096] [--per-block 100]
        [--reference-samples 100] [--encode-samples 2000] [--workdir DIR] [--json OUT]
        [--seed 0] [--quality 95] [--repeat 3] [--keep]
    python benchmarks/build_throughput.py --full [--recipe recipes/bearing-uav-90k.yaml]
        [--cities-from DATASET] [--workdir DIR] [--json OUT] [--no-dask]

``--full`` builds the four-city 90k recipe from existing city images with 1 worker, 2 workers
and Dask (2 local workers) and prints wall time, CPU time, samples/s, peak memory and the
scaling; see ``benchmarks/full_build.py``. Without it, everything runs in this one process,
each measurement twice: on one thread (OpenCV held to one thread too) and on ``L`` threads,
``L`` being the lanes one worker runs by default (``Scheduler.lanes``, one per core):

1. A synthetic city (``--size`` px, 0.25 m/px) is tiled into a dataset by
   ``build.tile_into``. Not timed.
2. **real** -- the ``sample`` step itself: ``build.sample_dataset`` (what ``bearing-data
   sample DATASET --workers 1`` runs) on a fresh copy of that dataset: the city decoded,
   every block's poses, patches, JPEGs and JSON written and journaled, ``metadata.csv``,
   the manifest and the commit. On ``L`` threads: the block units on the worker's ``L``
   lanes (the default); on one thread: ``Scheduler(threads=1)``.
3. **reference** -- the reference code's way (CONVENTIONS.md section 3), on
   ``--reference-samples`` poses of the real run: per sample, rotate the whole city with
   ``cv2.getRotationMatrix2D`` about the integer-truncated centre and ``cv2.warpAffine``
   (dsize = full image; on ``L`` threads: OpenCV's own threads), crop 256x256, JPEG-encode,
   write it plus the same JSON. Slow, so the rate is extrapolated from these samples.
4. **floor** -- the patch warp and the JPEG encode alone on the patches of about
   ``--encode-samples`` poses of the real run (whole blocks, spread over the city), warped
   the way the sample step warps them (from one copy of the block's part of the city) and
   each encoded right after its warp with the same encoder and quality, nothing written:
   what any sample step has to pay. On ``L`` threads the blocks are shared by ``L`` threads.
5. The table of rates and the targets (issue 19: the one-thread sample step at >= 85 % of the
   one-thread floor; earlier: >= 500 samples/s, >= 100x the reference, >= 40 % of the
   encode alone), each marked PASS or FAIL and naming the threads of both sides.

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
import resource
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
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
from bearing_data.build import rendering, sample_dataset, tile_into
from bearing_data.build.rendering import extract_patch, warp_patch
from bearing_data.dataset import load_dataset_city
from bearing_data.geometry import patch_corners
from bearing_data.io.codecs import encode_image, json_bytes
from bearing_data.parallel import Scheduler
from bearing_data.recipes import CitySpec, OutputOptions, Recipe, SamplingOptions, SyntheticSpec

CITY_ID = "bnch"
GSD = 0.25
CENTER = (139.6929, 35.6709)

#: The earlier issue's per-process targets (judged on L threads, the default).
TARGET_RATE = 500.0
TARGET_SPEEDUP = 100.0
TARGET_ENCODE_SHARE = 0.40
#: Issue 19: the sample step on one thread against the floor (warp + encode) on one thread.
TARGET_FLOOR_SHARE = 0.85

Patch = NDArray[np.uint8]


@dataclass
class Timing:
    """Samples done, wall seconds and process CPU seconds (all threads) of one measurement,
    and the part of those CPU seconds spent in the kernel."""

    samples: int
    seconds: float
    cpu_seconds: float
    parts: dict[str, float] = field(default_factory=dict)
    kernel_seconds: float = 0.0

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


def kernel_cpu() -> float:
    """This process's CPU seconds in the kernel so far (all threads)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_stime


@contextmanager
def cv2_threads(n: int) -> Iterator[None]:
    """OpenCV's own threads held to ``n`` (0: its default) for the block, then restored."""
    before = cv2.getNumThreads()
    if n:
        cv2.setNumThreads(n)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


def run_real(tiled: Path, out: Path, threads: int, per_block: int, seed: int) -> Timing:
    """Time ``sample_dataset`` on a fresh copy of the tiled dataset (the copy is not timed):
    ``threads`` 1 holds the units and OpenCV to one thread; 0 is the default (the lanes)."""
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(tiled, out)
    settle()
    with cv2_threads(threads):
        c0, k0 = time.process_time(), kernel_cpu()
        t0 = time.perf_counter()
        report = sample_dataset(
            out, per_block=per_block, seed=seed, scheduler=Scheduler(workers=1, threads=threads)
        )
        seconds = time.perf_counter() - t0
    cpu, kernel = time.process_time() - c0, kernel_cpu() - k0
    return Timing(report.samples, seconds, cpu, kernel_seconds=kernel)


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
    image: Patch, dataset: Path, rows: pd.DataFrame, out_dir: Path, quality: int, threads: int
) -> tuple[Timing, float]:
    """Time the reference way on ``rows``' poses (OpenCV on ``threads``, 0: its default);
    also the mean |difference| to our patches."""
    size = int(rows["patch_size"].iloc[0])
    records = {
        r.json_path: json.loads((dataset / r.json_path).read_text()) for r in rows.itertuples()
    }
    t_warp = 0.0
    patches: list[Patch] = []
    with cv2_threads(threads):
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


def block_warps(image: Patch, rows: pd.DataFrame) -> list[tuple[Patch, NDArray[np.float64]]]:
    """Per block of ``rows``: the source its patches are warped from and their warp matrices,
    as ``build.sampling.render_block`` makes them (``build.rendering.block_warps``; not
    timed: the copy is per block)."""
    size = int(rows["patch_size"].iloc[0])
    out = []
    for _, b in rows.groupby(["block_y", "block_x"], sort=True):
        us, vs, hs = (b[c].to_numpy(dtype=np.float64) for c in ("u", "v", "heading_deg"))
        source, affines, _ = rendering.block_warps(
            image, patch_corners(us, vs, size, hs), us, vs, hs, size
        )
        out.append((source, affines))
    return out


def _floor_blocks(
    blocks: list[tuple[Patch, NDArray[np.float64]]], size: int, quality: int
) -> tuple[float, float, int, int]:
    """Warp each patch and encode it at once, as the sample step does: warp seconds, encode
    seconds, patches, bytes. (A whole block's patches warped first and encoded after are
    19.6 MB of memory that a fresh process must fault in: 50-68 us a patch more.)"""
    t_warp = t_enc = 0.0
    count = n_bytes = 0
    clock = time.perf_counter
    for source, affines in blocks:
        for m in affines:
            t0 = clock()
            patch = warp_patch(source, m, size)
            t1 = clock()
            n_bytes += len(encode_image(patch, "jpg", quality, bgr=True))
            t_warp, t_enc = t_warp + t1 - t0, t_enc + clock() - t1
        count += len(affines)
    return t_warp, t_enc, count, n_bytes


def run_floor(
    blocks: list[tuple[Patch, NDArray[np.float64]]], size: int, quality: int, threads: int
) -> tuple[Timing, float]:
    """Time the patch warp and the JPEG encode alone (nothing written) on ``threads``
    threads, the blocks dealt out among them, OpenCV on one thread each (as the lanes of
    the sample step run); the parts are the warp and encode seconds summed over threads.
    Also returns the mean encoded size in bytes."""
    work: Callable[[list[tuple[Patch, NDArray[np.float64]]]], tuple[float, float, int, int]]
    work = lambda part: _floor_blocks(part, size, quality)  # noqa: E731
    with cv2_threads(1):
        c0, k0 = time.process_time(), kernel_cpu()
        t0 = time.perf_counter()
        if threads == 1:
            parts = [work(blocks)]
        else:
            with ThreadPoolExecutor(threads) as pool:
                parts = list(pool.map(work, [blocks[k::threads] for k in range(threads)]))
        seconds = time.perf_counter() - t0
        cpu, kernel = time.process_time() - c0, kernel_cpu() - k0
    warp, enc, count, n_bytes = (sum(p[k] for p in parts) for k in range(4))
    timing = Timing(int(count), seconds, cpu, {"warp": warp, "encode": enc}, kernel)
    return timing, n_bytes / max(count, 1)


def _floor_run(
    tag: str, blocks: list[tuple[Patch, NDArray[np.float64]]], size: int, quality: int, threads: int
) -> tuple[Timing, float]:
    """:func:`run_floor` after a flush and a pause, announced."""
    print(f"{tag} floor (warp + encode), {threads} thread(s) ...", flush=True)
    settle()
    return run_floor(blocks, size, quality, threads)


# --------------------------------------------------------------------------- report


def target(name: str, value: str, ok: bool) -> str:
    """One target line: name, measured value, PASS or FAIL."""
    return f"    {name:<44}{value:>12}   {'PASS' if ok else 'FAIL'}"


def _rates(results: dict[str, Any], tag: str) -> dict[str, float]:
    """The rates of one thread setting (tag "" for L threads, "_one_thread" for one)."""
    real, ref, floor = (results[k + tag] for k in ("real", "reference", "floor"))
    threads = 1 if tag else results["lanes"]
    # the encode alone: the floor run's encode seconds, summed over its threads
    encode = floor["samples"] * threads / floor["parts"]["encode"]
    rate = real["rate"]
    cpu = real["cpu_seconds"] / floor["cpu_seconds"] * floor["samples"] / real["samples"]
    return {"real": rate, "reference": ref["rate"], "floor": floor["rate"], "encode": encode,
            "speedup": rate / ref["rate"], "floor_share": rate / floor["rate"],
            "floor_share_cpu": 1 / cpu, "encode_share": rate / encode}  # fmt: skip


def kernel_line(real: dict[str, Any], floor: dict[str, Any]) -> str:
    """The kernel's CPU per sample of the real step and of the floor, one thread: the real
    step creates two files per sample, and what the kernel spends on their pages moves with
    the machine's memory (``fresh_memory.py``), the warp and encode do not."""
    real_us = real["kernel_seconds"] / real["samples"] * 1e6
    floor_us = floor["kernel_seconds"] / floor["samples"] * 1e6
    return (
        f"  kernel CPU per sample, 1 thread : real {real_us:.0f} us "
        f"({real['kernel_seconds']:.2f} s of {real['cpu_seconds']:.2f} CPU s), "
        f"floor {floor_us:.0f} us"
    )


def bracket_rates(all_rates: dict[str, list[float]]) -> list[float]:
    """The one-thread floor rate around each one-thread real step: the floor timed just after
    it, and from the second repeat on also just before it (the mean of their times)."""
    after, before = all_rates["floor_one_thread"], all_rates.get("floor_one_thread_before", [])
    lead = len(after) - len(before)  # the repeats with no floor before the real step
    return [a if k < lead else 2.0 / (1.0 / a + 1.0 / before[k - lead])
            for k, a in enumerate(after)]  # fmt: skip


def repeat_line(all_rates: dict[str, list[float]]) -> str:
    """Real / floor, one thread, within each repeat (the floor timed seconds before and after
    the real step): their median and range say how far the fastest-of-each ratio, which may
    pair two spells of the host, can be trusted."""
    floors = bracket_rates(all_rates)
    ratios = sorted(r / f for r, f in zip(all_rates["real_one_thread"], floors, strict=True))
    return (
        f"  real / floor within each repeat : median {float(np.median(ratios)):.1%}, "
        f"range {ratios[0]:.1%}-{ratios[-1]:.1%} over {len(ratios)} repeat(s), 1 thread "
        "(the floor timed around each real step)"
    )


def report(results: dict[str, Any]) -> str:
    """The printed table."""
    lanes = results["lanes"]
    one, many = _rates(results, "_one_thread"), _rates(results, "")
    floor1 = results["floor_one_thread"]
    warp_us = floor1["parts"]["warp"] / floor1["samples"] * 1e6
    enc_us = floor1["parts"]["encode"] / floor1["samples"] * 1e6
    ref1 = results["reference_one_thread"]
    whole_ms = ref1["parts"]["whole-image warp"] / ref1["samples"] * 1e3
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
        f"(all rates in --json); L = {lanes} thread(s), the lanes of one worker",
        "",
        f"  {'measurement':<54}{'samples':>8}{'seconds':>10}{'samples/s':>12}{'cpu/wall':>10}",
        f"  {'-' * 94}",
    ]

    def line(name: str, t: dict[str, Any]) -> str:
        util = t["cpu_seconds"] / t["seconds"] if t["seconds"] > 0 else 0.0
        return f"  {name:<54}{t['samples']:>8}{t['seconds']:>10.3f}{t['rate']:>12.1f}{util:>10.2f}"

    for tag, threads in (("_one_thread", "1 thread"), ("", f"{lanes} threads")):
        lines += [
            line(f"real sample step, {threads}", results["real" + tag]),
            line(f"floor: patch warp + JPEG encode, {threads}", results["floor" + tag]),
            line(f"reference (rotate whole city, crop, write), {threads}",
                 results["reference" + tag]),
        ]  # fmt: skip
    lines += [
        f"  {'-' * 94}",
        "  ratios, the same threads on both sides      1 thread    " + f"{lanes} threads",
        f"    real / floor (warp + encode)            {one['floor_share']:>9.1%}"
        f"   {many['floor_share']:>9.1%}",
        f"    real / encode alone                     {one['encode_share']:>9.1%}"
        f"   {many['encode_share']:>9.1%}   (encode alone: {one['encode']:.0f} / "
        f"{many['encode']:.0f} patches/s)",
        f"    speed-up real / reference               {one['speedup']:>9.1f}x"
        f"  {many['speedup']:>9.1f}x",
        f"    real / floor on CPU seconds             {one['floor_share_cpu']:>9.1%}"
        "               (one thread: little moved by other jobs on the machine)",
        f"  floor per patch, one thread     : warp {warp_us:.0f} us + encode {enc_us:.0f} us "
        f"= {warp_us + enc_us:.0f} us",
        kernel_line(results["real_one_thread"], results["floor_one_thread"]),
        repeat_line(results["all_rates"]),
        f"  mean JPEG size                  : {results['mean_jpeg_bytes'] / 1024:10.1f} KiB",
        f"  whole-image warp, one thread    : {whole_ms:10.2f} ms = "
        f"{whole_ms * 1e3 / warp_us:.0f}x the patch warp (not a target)",
        f"  mean |reference - real| patch   : {results['reference_mean_abs_diff']:10.2f} "
        "(0-255; integer centre vs sub-pixel)",
        "",
        "  targets",
        target(
            f"real >= {TARGET_FLOOR_SHARE:.0%} of floor, 1 vs 1 thread",
            f"{one['floor_share']:.1%}",
            one["floor_share"] >= TARGET_FLOOR_SHARE,
        ),
        target(
            f"real >= {TARGET_RATE:.0f} samples/s, {lanes} threads",
            f"{many['real']:.1f}",
            many["real"] >= TARGET_RATE,
        ),
        target(
            f"speed-up >= {TARGET_SPEEDUP:.0f}x, {lanes} vs {lanes} threads",
            f"{many['speedup']:.1f}x",
            many["speedup"] >= TARGET_SPEEDUP,
        ),
        target(
            f"real >= {TARGET_ENCODE_SHARE:.0%} of encode, {lanes} vs {lanes} threads",
            f"{many['encode_share']:.1%}",
            many["encode_share"] >= TARGET_ENCODE_SHARE,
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
    cv2_threads_default = cv2.getNumThreads()
    lanes = Scheduler(workers=1).lanes
    runs: dict[str, list[Timing]] = {}
    try:
        print(f"tiling a {args.size}x{args.size} synthetic city (not timed) ...", flush=True)
        tiled = tmp / "tiled"
        make_tiled(tiled, args.size, args.per_block, args.seed, args.quality)
        image = load_dataset_city(tiled, CITY_ID, with_dsm=False)[0].bgr
        blocks: list[tuple[Patch, NDArray[np.float64]]] = []
        size = 0  # the patch size, read with the floor's poses from the first real run
        for r in range(args.repeat):
            tag = f"[{r + 1}/{args.repeat}]"
            # Each real step is bracketed by its floor on the same threads (before it once the
            # floor's poses exist: they come from the first real run), so that a within-repeat
            # ratio pairs measurements seconds apart, not a minute.
            for threads, name, n_floor, floor_name in (
                (1, "real_one_thread", 1, "floor_one_thread"),
                (0, "real", lanes, "floor"),
            ):
                if blocks:
                    runs.setdefault(floor_name + "_before", []).append(
                        _floor_run(tag, blocks, size, args.quality, n_floor)[0]
                    )
                print(f"{tag} real sample step, {threads or lanes} thread(s) ...", flush=True)
                run = run_real(tiled, tmp / "real", threads, args.per_block, args.seed)
                runs.setdefault(name, []).append(run)
                if not blocks:  # whole blocks spread over the city, about --encode-samples poses
                    meta = pd.read_csv(tmp / "real" / layout.METADATA)
                    size = int(meta["patch_size"].iloc[0])
                    keys = meta[["block_y", "block_x"]].drop_duplicates()
                    keys = spread(keys, max(1, round(args.encode_samples / args.per_block)))
                    blocks = block_warps(image, meta.merge(keys, on=["block_y", "block_x"]))
                floor, mean_bytes = _floor_run(tag, blocks, size, args.quality, n_floor)
                runs.setdefault(floor_name, []).append(floor)
            ref_rows = spread(meta, args.reference_samples)
            for threads, name in ((1, "reference_one_thread"), (0, "reference")):
                print(f"{tag} reference, {args.reference_samples} samples, "
                      f"{threads or cv2_threads_default} thread(s) ...", flush=True)  # fmt: skip
                ref_dir = tmp / "reference"
                settle()
                ref, diff = run_reference(
                    image, tmp / "real", ref_rows, ref_dir, args.quality, threads
                )
                runs.setdefault(name, []).append(ref)
                shutil.rmtree(ref_dir, ignore_errors=True)
    finally:
        if args.keep:
            print(f"files kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    fastest = {name: min(ts, key=lambda t: t.seconds) for name, ts in runs.items()}
    real = fastest["real"]
    ref1 = fastest["reference_one_thread"]
    results: dict[str, Any] = {
        "size": args.size,
        "blocks": real.samples // args.per_block,
        "per_block": args.per_block,
        "patch_size": size,
        "quality": args.quality,
        "workdir": str(args.workdir or Path(tempfile.gettempdir())),
        "cv2_threads": cv2_threads_default,
        "lanes": lanes,
        "repeat": args.repeat,
        "load_average_1min": load,
        "load_average_1min_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else load,
        "all_rates": {name: [t.rate for t in ts] for name, ts in runs.items()},
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}",
        **{name: {**asdict(t), "rate": t.rate} for name, t in fastest.items()},
        "mean_jpeg_bytes": mean_bytes,
        "whole_image_warp_seconds": ref1.parts["whole-image warp"] / ref1.samples,
        "reference_mean_abs_diff": diff,
    }
    one, many = _rates(results, "_one_thread"), _rates(results, "")
    results["ratios"] = {"one_thread": one, f"{lanes}_threads": many}
    results["targets"] = {
        "floor_share_one_thread": {"target": TARGET_FLOOR_SHARE,
                                   "pass": one["floor_share"] >= TARGET_FLOOR_SHARE},
        "rate": {"target": TARGET_RATE, "pass": many["real"] >= TARGET_RATE},
        "speedup": {"target": TARGET_SPEEDUP, "pass": many["speedup"] >= TARGET_SPEEDUP},
        "encode_share": {"target": TARGET_ENCODE_SHARE,
                         "pass": many["encode_share"] >= TARGET_ENCODE_SHARE},
    }  # fmt: skip
    print(report(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")
        print(f"results saved to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
