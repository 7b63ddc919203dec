"""Throughput of the ``sample`` step: bearing_data's patch warp against the reference rotation.

Usage::

    python benchmarks/build_throughput.py [--size 4096] [--per-block 100] [--blocks 20]
        [--reference-samples 20] [--workdir DIR] [--json OUT] [--seed 0] [--quality 95]
        [--repeat 3] [--cv2-threads N] [--keep]
    python benchmarks/build_throughput.py --full [--recipe recipes/bearing-uav-90k.yaml]
        [--cities-from DATASET] [--workdir DIR] [--json OUT] [--no-dask]

``--full`` builds the four-city 90k recipe from existing city images with 1 worker, 2 workers
and Dask (2 local workers) and prints wall time, samples/s, peak memory and the scaling; see
``benchmarks/full_build.py``. Without it:

One process, four measurements on the same city image and the same poses:

1. **real** -- what ``bearing_data.build._sample_city`` does per block: ``render_block`` (poses,
   patch warp, JPEG, per-sample JSON, metadata row), every file written through a
   :class:`bearing_data.output.Stage`, and the metadata ``DataFrame`` of all rows. City synthesis,
   tiling and the stage commit are not timed.
2. **reference** -- the reference code's way (CONVENTIONS.md section 3): per sample, rotate the
   whole city with ``cv2.getRotationMatrix2D`` about the integer-truncated centre and
   ``cv2.warpAffine`` (dsize = full image), crop 256x256, JPEG-encode, write it plus the same JSON.
   Slow, so only ``--reference-samples`` samples are run and the rate is extrapolated.
3. **encode-only** -- ``bearing_data.output.encode_image`` on the pre-extracted patches of the
   real run (same encoder and quality, no writes): the floor any sample step has to pay.
4. The table of rates and the issue's targets (>= 500 samples/s, >= 100x the reference,
   >= 40 % of encode-only), each marked PASS or FAIL.

The city comes from ``bearing_data.synth.io.synthetic_city`` when that imports, else from a
deterministic multi-octave random texture of the same size (the run says which; the texture is
smoother than imagery, so its JPEGs are smaller and cheaper). Each measurement runs ``--repeat``
times and the fastest run is reported (the machine may be shared); ``--json OUT`` saves the
results, every run's rate included. Files go to a temporary folder (inside ``--workdir`` when
given), removed at the end unless ``--keep``. Runs from a checkout without installing.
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
from affine import Affine
from numpy.typing import NDArray
from pyproj import Transformer

# Run from a checkout without installing: put the repository root first on the path.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data import layout
from bearing_data.city import CityImage, NodataPolicy
from bearing_data.geometry import BlockIndex, GridSpec
from bearing_data.georef import WGS84, Georeference, utm_crs_for
from bearing_data.metadata import METADATA_COLUMNS
from bearing_data.output import Stage, encode_image
from bearing_data.recipes import CameraSpec, GridOptions, OutputOptions, SamplingOptions
from bearing_data.rendering import extract_patch
from bearing_data.sampling import SampleContext, render_block

CITY_ID = "bench"
GSD = 0.25
CENTER = (139.6929, 35.6709)

#: The issue's per-process targets.
TARGET_RATE = 500.0
TARGET_SPEEDUP = 100.0
TARGET_ENCODE_SHARE = 0.40

Patch = NDArray[np.uint8]


@dataclass
class KeptSample:
    """One sample of the real run, redone the reference way: pose, JSON path and record."""

    u: float
    v: float
    heading_deg: float
    json_rel: str
    record: dict[str, Any]


@dataclass
class Timing:
    """Samples done, wall seconds and process CPU seconds of one measurement."""

    samples: int
    seconds: float
    cpu_seconds: float
    parts: dict[str, float] = field(default_factory=dict)

    @property
    def rate(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else math.inf


# --------------------------------------------------------------------------- city


def fallback_texture(size: int, seed: int) -> Patch:
    """A deterministic smooth random RGB texture: bicubic-upsampled noise octaves, 1/f-ish."""
    rng = np.random.default_rng(seed)
    acc = np.zeros((size, size, 3), dtype=np.float32)
    total = 0.0
    cells = 8
    while cells <= size:
        amp = 1.0 / math.sqrt(cells)
        noise = rng.standard_normal((cells, cells, 3)).astype(np.float32)
        acc += amp * cv2.resize(noise, (size, size), interpolation=cv2.INTER_CUBIC)
        total += amp
        cells *= 4
    acc *= 60.0 / total
    acc += 128.0
    return np.ascontiguousarray(np.clip(acc, 0, 255).astype(np.uint8))


def north_up_georef(size: int) -> Georeference:
    """North-up UTM grid of ``GSD`` m/px centred on ``CENTER`` (as synthetic cities use)."""
    lon, lat = CENTER
    crs = utm_crs_for(lon, lat)
    east, north = Transformer.from_crs(WGS84, crs, always_xy=True).transform(lon, lat)
    tf = Affine(GSD, 0.0, east - size / 2 * GSD, 0.0, -GSD, north + size / 2 * GSD)
    return Georeference(crs, tf, size, size)


def make_city(size: int, seed: int) -> tuple[CityImage, str]:
    """The benchmark city and a description of where it came from."""
    try:
        from bearing_data.synth.io import synthetic_city
    except ImportError as exc:
        rgb = fallback_texture(size, seed)
        city = CityImage(CITY_ID, rgb, north_up_georef(size), None, Path(f"texture:seed={seed}"))
        return city, f"fallback random texture (synthetic_city not importable: {exc})"
    return synthetic_city(CITY_ID, seed=seed, size=size, gsd=GSD, center=CENTER), "synthetic_city"


def make_context(city: CityImage, per_block: int, seed: int, quality: int) -> SampleContext:
    """The context ``_sample_city`` builds, with default recipe options otherwise."""
    grid_opts = GridOptions()
    grid = GridSpec(
        city.width,
        city.height,
        grid_opts.tile_size,
        grid_opts.stride_tiles,
        grid_opts.sampling_half,
    )
    output = OutputOptions(jpeg_quality=quality)
    tile_paths = {
        t.name(city.city_id): layout.tile_path(
            city.city_id, t.name(city.city_id), output.image_format
        )
        for t in grid.tiles()
    }
    return SampleContext(
        city=city,
        grid=grid,
        sampling=SamplingOptions(per_block=per_block),
        output=output,
        nodata=NodataPolicy(),
        camera=CameraSpec(),
        seed=seed,
        tile_paths=tile_paths,
    )


def spread_blocks(grid: GridSpec, n: int) -> list[BlockIndex]:
    """``n`` blocks spread evenly over the city (all of them when ``n`` is larger)."""
    blocks = grid.blocks()
    if n >= len(blocks):
        return blocks
    idx = np.linspace(0, len(blocks) - 1, n).round().astype(int)
    return [blocks[i] for i in idx]


# --------------------------------------------------------------------------- measurements


def run_real(
    ctx: SampleContext, blocks: list[BlockIndex], stage: Stage, keep: int
) -> tuple[Timing, list[dict[str, Any]], list[KeptSample]]:
    """Time the sample step as ``_sample_city`` runs it; return its rows and ``keep`` poses."""
    rows: list[dict[str, Any]] = []
    t_render = t_write = 0.0
    c0 = time.process_time()
    t0 = time.perf_counter()
    for block in blocks:
        a = time.perf_counter()
        result = render_block(ctx, block)
        b = time.perf_counter()
        stage.write_many(result.files)  # as build._sample_city: writes overlap the next block
        rows.extend(result.rows)
        t_render += b - a
        t_write += time.perf_counter() - b
    a = time.perf_counter()
    stage.flush()
    t_write += time.perf_counter() - a
    a = time.perf_counter()
    df = pd.DataFrame(rows, columns=list(METADATA_COLUMNS))
    t_df = time.perf_counter() - a
    seconds = time.perf_counter() - t0
    timing = Timing(
        len(df),
        seconds,
        time.process_time() - c0,
        {"render_block": t_render, "writes": t_write, "dataframe": t_df},
    )

    picks = np.linspace(0, len(rows) - 1, min(keep, len(rows))).round().astype(int)
    kept = []
    for i in sorted(set(picks.tolist())):
        row = rows[i]
        record = json.loads((stage.path / row["json_path"]).read_text())
        kept.append(KeptSample(row["u"], row["v"], row["heading_deg"], row["json_path"], record))
    return timing, rows, kept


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
    ctx: SampleContext, poses: list[KeptSample], out_dir: Path
) -> tuple[Timing, float]:
    """Time the reference way on ``poses``; also return the mean |difference| to our patches."""
    city, size = ctx.city, ctx.sampling.patch_size
    ext, quality = ctx.output.image_format, ctx.output.jpeg_quality
    t_warp = 0.0
    patches: list[Patch] = []
    c0 = time.process_time()
    t0 = time.perf_counter()
    for p in poses:
        a = time.perf_counter()
        patch = reference_patch(city.bgr, p.u, p.v, p.heading_deg, size)
        t_warp += time.perf_counter() - a
        target = out_dir / p.json_rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.with_suffix(f".{ext}").write_bytes(encode_image(patch, ext, quality, bgr=True))
        target.write_text(json.dumps(p.record) + "\n")
        patches.append(patch)
    seconds = time.perf_counter() - t0
    timing = Timing(len(poses), seconds, time.process_time() - c0, {"whole-image warp": t_warp})
    diffs = [
        np.abs(
            ref.astype(np.int16)
            - extract_patch(city.bgr, p.u, p.v, p.heading_deg, size).astype(np.int16)
        ).mean()
        for ref, p in zip(patches, poses, strict=True)
    ]
    return timing, float(np.mean(diffs)) if diffs else 0.0


def run_encode_only(
    ctx: SampleContext, rows: list[dict[str, Any]], chunk: int = 100
) -> tuple[Timing, float, float]:
    """Time ``encode_image`` alone on the real run's patches, extracted beforehand by chunks.

    Returns the encode timing, the seconds the patch extraction took on its own (for the
    warp-only comparison) and the mean encoded size in bytes.
    """
    ext, quality = ctx.output.image_format, ctx.output.jpeg_quality
    size = ctx.sampling.patch_size
    seconds = cpu = warp = 0.0
    n_bytes = 0
    for start in range(0, len(rows), chunk):
        t0 = time.perf_counter()
        patches = [
            extract_patch(
                ctx.city.bgr, r["u"], r["v"], r["heading_deg"], size, border=ctx.sampling.border
            )
            for r in rows[start : start + chunk]
        ]
        warp += time.perf_counter() - t0
        c0 = time.process_time()
        t0 = time.perf_counter()
        for patch in patches:
            n_bytes += len(encode_image(patch, ext, quality, bgr=True))
        seconds += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return Timing(len(rows), seconds, cpu), warp, n_bytes / max(len(rows), 1)


# --------------------------------------------------------------------------- report


def target(name: str, value: str, ok: bool) -> str:
    """One target line: name, measured value, PASS or FAIL."""
    return f"    {name:<32}{value:>12}   {'PASS' if ok else 'FAIL'}"


def report(results: dict[str, Any]) -> str:
    """The printed table."""
    real, ref, enc = results["real"], results["reference"], results["encode_only"]
    speedup, share = results["speedup"], results["encode_share"]
    whole_ms = results["whole_image_warp_seconds"] * 1e3
    patch_us = results["patch_warp_seconds"] * 1e6
    lines = [
        "",
        "bearing_data sample-step throughput (one process)",
        f"  city      : {results['size']}x{results['size']} px, {results['city_source']}",
        f"  samples   : {results['blocks']} blocks x {results['per_block']} per block, "
        f"patch {results['patch_size']} px, {results['format']} q{results['quality']}",
        f"  machine   : {results['machine']}, cv2 {cv2.__version__} "
        f"with {results['cv2_threads']} thread(s), 1-min load {results['load_average_1min']:.2f}",
        f"  timing    : fastest of {results['repeat']} run(s) of each measurement "
        f"(all rates in --json)",
        "",
        f"  {'measurement':<44}{'samples':>8}{'seconds':>10}{'samples/s':>12}{'cpu/wall':>10}",
        f"  {'-' * 84}",
    ]

    def line(name: str, t: dict[str, Any]) -> str:
        util = t["cpu_seconds"] / t["seconds"] if t["seconds"] > 0 else 0.0
        return f"  {name:<44}{t['samples']:>8}{t['seconds']:>10.3f}{t['rate']:>12.1f}{util:>10.2f}"

    def part(name: str, seconds: float, total: float) -> str:
        return f"  {'    ' + name:<44}{'':>8}{seconds:>10.3f}{'':>12}{seconds / total:>9.0%} "

    lines.append(line("real (render_block + Stage writes + df)", real))
    for k in ("render_block", "writes", "dataframe"):
        lines.append(part(k, real["parts"][k], real["seconds"]))
    lines.append(line("reference (rotate whole city, crop, write)", ref))
    lines.append(part("whole-image warp", ref["parts"]["whole-image warp"], ref["seconds"]))
    lines.append(line("encode-only (encode_image, no writes)", enc))
    lines += [
        f"  {'-' * 84}",
        f"  speed-up real / reference       : {speedup:10.1f}x",
        f"  real as share of encode-only    : {share:10.1%}",
        f"  mean JPEG size                  : {results['mean_jpeg_bytes'] / 1024:10.1f} KiB",
        f"  warp alone: whole image / patch : {whole_ms:10.2f} ms / {patch_us:.0f} us "
        f"= {whole_ms * 1e3 / patch_us:.0f}x (not a target)",
        f"  mean |reference - real| patch   : {results['reference_mean_abs_diff']:10.2f} "
        "(0-255; integer centre vs sub-pixel)",
        "",
        "  targets (per process)",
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
    ap.add_argument("--blocks", type=int, default=20, help="blocks in the real run")
    ap.add_argument(
        "--reference-samples", type=int, default=20, help="samples run the reference way (slow)"
    )
    ap.add_argument(
        "--workdir",
        type=Path,
        default=None,
        help="folder for the temporary output (default: system temp)",
    )
    ap.add_argument("--json", type=Path, default=None, help="save the results to this file")
    ap.add_argument("--seed", type=int, default=0, help="city and pose seed")
    ap.add_argument("--quality", type=int, default=95, help="JPEG quality")
    ap.add_argument(
        "--cv2-threads",
        type=int,
        default=None,
        help="cv2.setNumThreads before the run (default: OpenCV's own)",
    )
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs of each measurement; the fastest is reported"
    )
    ap.add_argument("--keep", action="store_true", help="keep the written files")
    args = ap.parse_args(argv)
    for name in ("size", "per_block", "blocks", "reference_samples", "repeat"):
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
    if args.cv2_threads is not None:
        cv2.setNumThreads(args.cv2_threads)

    print(f"making a {args.size}x{args.size} city ...", flush=True)
    t = time.perf_counter()
    city, source = make_city(args.size, args.seed)
    print(f"  city from {source} ({time.perf_counter() - t:.1f} s, not timed)", flush=True)

    ctx = make_context(city, args.per_block, args.seed, args.quality)
    blocks = spread_blocks(ctx.grid, args.blocks)

    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bearing-bench-", dir=args.workdir))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    try:
        # Warm-up block (first OpenCV, pyproj and JSON calls): rendered, discarded, not timed.
        render_block(ctx, blocks[0])
        reals, refs, encs = [], [], []
        warps: list[float] = []
        for r in range(args.repeat):
            print(
                f"[{r + 1}/{args.repeat}] real run: {len(blocks)} blocks x {args.per_block} ...",
                flush=True,
            )
            stage = Stage(root=tmp, path=tmp / f"real-{r}")
            stage.path.mkdir()
            real, rows, kept = run_real(ctx, blocks, stage, args.reference_samples)
            reals.append(real)
            print(f"[{r + 1}/{args.repeat}] reference run: {len(kept)} samples ...", flush=True)
            ref, diff = run_reference(ctx, kept, tmp / f"reference-{r}")
            refs.append(ref)
            print(f"[{r + 1}/{args.repeat}] encode-only run ...", flush=True)
            enc, warp, mean_bytes = run_encode_only(ctx, rows)
            encs.append(enc)
            warps.append(warp / len(rows))
            if not args.keep:
                shutil.rmtree(stage.path)
                shutil.rmtree(tmp / f"reference-{r}")
    finally:
        if args.keep:
            print(f"files kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    real, ref, enc = (min(ts, key=lambda t: t.seconds) for ts in (reals, refs, encs))

    results: dict[str, Any] = {
        "size": args.size,
        "city_source": source,
        "blocks": len(blocks),
        "per_block": args.per_block,
        "patch_size": ctx.sampling.patch_size,
        "format": ctx.output.image_format,
        "quality": ctx.output.jpeg_quality,
        "cv2_threads": cv2.getNumThreads(),
        "repeat": args.repeat,
        "load_average_1min": load,
        "all_rates": {
            "real": [t.rate for t in reals],
            "reference": [t.rate for t in refs],
            "encode_only": [t.rate for t in encs],
        },
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}",
        "real": {**asdict(real), "rate": real.rate},
        "reference": {**asdict(ref), "rate": ref.rate},
        "encode_only": {**asdict(enc), "rate": enc.rate},
        "speedup": real.rate / ref.rate,
        "encode_share": real.rate / enc.rate,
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
