"""Cities on the workers: a 16-city build from the 32,768 px source of ``large_source.py`` with
one worker and with two, side by side in one run, byte for byte; and a per-city profile.

Usage (from the repository root)::

    PYTHONPATH=$PWD python benchmarks/city_scaling.py --source /tmp/big/ortho.vrt
    PYTHONPATH=$PWD python benchmarks/city_scaling.py            # writes the source first (slow)
    PYTHONPATH=$PWD python benchmarks/city_scaling.py --source S --repeat 2 --json out.json

1. ``cities SOURCE --size-m 1024 --gsd 0.25``; 16 of its cities, spread over the source, into a
   recipe with ``sampling.per_block: 1`` (the measure is the cities, not the sampling).
2. ``build`` with ``--workers 1`` and ``BEARING_DATA_THREADS=1`` (one thread: lanes, OpenCV
   and GDAL), then with ``--workers 2`` (two pool processes of one thread each: a city unit on
   a worker reads with one GDAL thread, as a block unit warps with one OpenCV thread), each in
   a child process, ``--repeat`` times in turn. Wall seconds, the ratio, the CPU seconds of
   the whole tree and of its busiest process (their quotient bounds the speed-up on an idle
   machine), the CPU seconds of the main process (the driver: submitting units, collecting
   them, the tables and the manifest) and the peak RSS of the process tree.
3. Every file of the two datasets hashed: the manifests and all files must be identical.
4. The per-city profile, in a child pinned to one CPU, over ``--profile`` cities: CPU seconds
   (wall seconds would measure a shared machine's load) per stage of a city unit (read: a
   plain window read of the source under the city, decoding what the warp decodes; warp: the
   ingest minus that read; write GeoTIFF: ``write_city``; tile: ``tile_city``; pixel cache),
   then its block units at 1 and at 100 poses per block; and the MB a city reads from the
   source's files (pro rata of their area) and writes.

On a shared Linux machine with autogroup scheduling (``/proc/sys/kernel/sched_autogroup_enabled``)
a build's processes share one session's slice of the CPUs, however many workers it has: compare
wall times only on an idle machine, and read the CPU balance otherwise.

Target (issue 19): the two-worker build >= 1.7x the one-worker build, byte-identical.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from large_source import CLI, pick, run_measured, write_source

STAGES = ("read", "warp", "write GeoTIFF", "tile", "pixel cache", "blocks (1 pose)",
          "blocks (100 poses)")  # fmt: skip


def tree_hashes(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, by relative path."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


def folder_mb(folder: Path) -> float:
    """MB of the files under ``folder``."""
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 2**20


def window_mb(vrt: Path, box: tuple[float, float, float, float]) -> float:
    """MB of the source's files that fall in ``box`` (its CRS), pro rata of each file's area:
    what a city unit reads from the source's storage."""
    import rasterio
    from rasterio.coords import BoundingBox

    total = 0.0
    for tif in sorted(vrt.parent.glob("*.tif")):
        with rasterio.open(tif) as ds:
            b: BoundingBox = ds.bounds
        w = max(0.0, min(b.right, box[2]) - max(b.left, box[0]))
        h = max(0.0, min(b.top, box[3]) - max(b.bottom, box[1]))
        total += tif.stat().st_size * w * h / ((b.right - b.left) * (b.top - b.bottom))
    return total / 2**20


def profile_child(recipe_path: Path, n: int) -> None:
    """(In the child, pinned to one CPU) seconds of each stage for ``n`` cities; print JSON."""
    import numpy as np
    import rasterio
    from rasterio.warp import transform_bounds

    from bearing_data.build.ingest import ingest_city
    from bearing_data.build.tiling import make_grid, tile_city, write_city
    from bearing_data.build.units import BlockJob, BlockTask, cache_pixels, run_block_task
    from bearing_data.io.staging import Stage
    from bearing_data.recipes import load_recipe
    from bearing_data.sources.city import GDAL_THREADS

    GDAL_THREADS.set("1")
    recipe = load_recipe(recipe_path)
    idx = sorted({round(i) for i in np.linspace(0, len(recipe.cities) - 1, n)})
    rows = []
    for spec in (recipe.cities[i] for i in idx):
        work = Path(tempfile.mkdtemp(prefix="bd-prof-", dir="/tmp"))
        try:
            t: dict[str, Any] = {}
            t0 = time.process_time()
            city, source = ingest_city(spec, recipe)
            ingest = time.process_time() - t0
            assert spec.image is not None
            g = city.georef
            corners = [*g.pixel_to_crs(0, g.height), *g.pixel_to_crs(g.width, 0)]
            with rasterio.Env(GDAL_NUM_THREADS="1"), rasterio.open(spec.image) as src:
                box = transform_bounds(g.crs.to_wkt(), src.crs, *map(float, corners))
                t0 = time.process_time()
                src.read([1, 2, 3], window=src.window(*box).round_offsets().round_lengths())
                t["read"] = time.process_time() - t0
            t["warp"] = ingest - t["read"]
            stage = Stage(root=work, path=work / "stage")
            grid = make_grid(city, recipe.grid)
            t0 = time.process_time()
            write_city(stage, city, grid, source=source)
            t["write GeoTIFF"] = time.process_time() - t0
            t0 = time.process_time()
            tiles, _ = tile_city(stage, city, grid, recipe.output)
            t["tile"] = time.process_time() - t0
            t0 = time.process_time()
            cache_pixels(stage.path, city)
            t["pixel cache"] = time.process_time() - t0
            for per in (1, 100):
                r = replace(recipe, sampling=replace(recipe.sampling, per_block=per))
                paths = tuple(zip(tiles["tile_id"], tiles["path"], strict=True))
                job = BlockJob(stage.path, spec.id, stage.path, r, paths)
                t0 = time.process_time()
                for b in grid.blocks():
                    run_block_task(BlockTask(job, b))
                t[f"blocks ({per} pose{'s' * (per > 1)})"] = time.process_time() - t0
                t[f"sat MB ({per})"] = folder_mb(stage.path / "sat")
                shutil.rmtree(stage.path / "sat", ignore_errors=True)
            t["source MB"] = window_mb(spec.image, box)
            written = {"rsi.tif": "cities", "tiles": "tiles", "pixel cache": ".bearing-journal"}
            t["written MB"] = {k: folder_mb(stage.path / v) for k, v in written.items()}
            rows.append({"city": spec.id, "px": city.width, "blocks": len(grid.blocks()), **t})
            del city
        finally:
            shutil.rmtree(work, ignore_errors=True)
    print(json.dumps({"cities": rows, "cpus": sorted(os.sched_getaffinity(0))}))


def build_once(recipe: Path, out: Path, workers: int) -> dict[str, Any]:
    """One measured build; its figures (wall, peak RSS, the driver's CPU seconds)."""
    threads = {"BEARING_DATA_THREADS": "1"} if workers == 1 else {}
    r = run_measured([*CLI, "build", str(recipe), "--out", str(out), "--workers", str(workers)],
                     env=threads)  # fmt: skip
    return {"workers": workers, "seconds": r["seconds"], "tree_peak_mb": r["tree_peak_mb"],
            "max_process_mb": r["max_process_mb"], "driver_cpu_s": r["driver_cpu_s"],
            "cpu_s": r["cpu_s"], "sys_s": r["sys_s"], "busiest_cpu_s": r["process_cpu_s"][0],
            "summary": r["stderr"].strip().splitlines()[-1]}  # fmt: skip


def report(result: dict[str, Any]) -> None:
    print(f"source: {result['source']}; {result['built']} cities of {result['px']} px, "
          f"load average before {result['load_before']}, after {result['load_after']}")  # fmt: skip
    print("run | workers (threads each) | wall s | CPU s (all processes) | of them in the kernel "
          "| busiest process CPU s | driver CPU s | tree peak MB | largest process MB")  # fmt: skip
    for i, b in enumerate(result["builds"]):
        print(f"{i // 2 + 1} | {b['workers']} (1) | {b['seconds']:.1f} | {b['cpu_s']:.1f} | "
              f"{b['sys_s']:.1f} | "
              f"{b['busiest_cpu_s']:.1f} | {b['driver_cpu_s']:.1f} | {b['tree_peak_mb']:.0f} | "
              f"{b['max_process_mb']:.0f}")  # fmt: skip
    cores = result["cores"]
    for i, ratio in enumerate(result["ratios"], start=1):
        one, two = result["builds"][2 * i - 2], result["builds"][2 * i - 1]
        bound = one["cpu_s"] / max(two["busiest_cpu_s"], two["cpu_s"] / cores)
        print(f"run {i}: 2 workers {ratio:.2f}x one worker in wall time (one thread per worker "
              f"on both sides); {bound:.2f}x on {cores} idle cores from the CPU seconds (one "
              "worker's over the larger of the busiest process's and all / cores)")  # fmt: skip
    print(f"bytes: {result['identical']}")
    prof = result.get("profile")
    if prof:
        rows = prof["cities"]
        total = sum(sum(r[s] for s in STAGES[:-1]) for r in rows) / len(rows)
        print(f"profile ({len(rows)} cities, CPU seconds on one CPU {prof['cpus']}; share of a "
              f"city's work with 1 pose per block, {total:.2f} s):")  # fmt: skip
        for s in STAGES:
            mean = sum(r[s] for r in rows) / len(rows)
            share = f"{100 * mean / total:4.0f} %" if s != STAGES[-1] else "     -"
            print(f"  {s:<20} {mean:6.2f} s  {share}")
        if "source MB" in rows[0]:
            written = {k: sum(r["written MB"][k] for r in rows) / len(rows) for k in
                       rows[0]["written MB"]}  # fmt: skip
            mb = {k: sum(r[k] for r in rows) / len(rows) for k in ("source MB", "sat MB (100)")}
            print(f"  per city: {mb['source MB']:.0f} MB of the source's files read; written "
                  + ", ".join(f"{k} {v:.0f} MB" for k, v in written.items())
                  + f"; samples at 100 poses per block {mb['sat MB (100)']:.0f} MB")  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, help="the VRT of large_source.py --write-source")
    parser.add_argument("--cities", type=int, default=16)
    parser.add_argument("--gsd", type=float, default=0.25)
    parser.add_argument("--size-m", type=float, default=1024.0, help="side of a city")
    parser.add_argument("--repeat", type=int, default=1, help="pairs of builds (0: profile only)")
    parser.add_argument("--profile", type=int, default=2, help="cities to profile (0: none)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--profile-child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.profile_child is not None:
        profile_child(args.profile_child, args.profile)
        return 0
    work = Path(tempfile.mkdtemp(prefix="bd-scaling-", dir="/tmp"))
    try:
        vrt = args.source or write_source(work, 4, 8192, 0.25)
        every = work / "cities.yaml"
        run_measured([*CLI, "cities", str(vrt), "--size-m", str(args.size_m),
                      "--gsd", str(args.gsd), "--out", str(every)])  # fmt: skip
        chosen = pick(yaml.safe_load(every.read_text()), args.cities)
        recipe = work / "recipe.yaml"
        recipe.write_text(yaml.safe_dump(chosen, sort_keys=False, default_flow_style=None))
        load = " ".join(f"{v:.1f}" for v in os.getloadavg())
        result: dict[str, Any] = {"source": str(vrt), "built": len(chosen["cities"]),
                                  "px": round(args.size_m / args.gsd), "builds": [], "ratios": [],
                                  "load_before": load,
                                  "cores": len(os.sched_getaffinity(0))}  # fmt: skip
        hashes: dict[int, dict[str, str]] = {}
        for _ in range(args.repeat):
            pair = {}
            for workers in (1, 2):
                out = work / f"w{workers}"
                shutil.rmtree(out, ignore_errors=True)
                pair[workers] = build_once(recipe, out, workers)
                result["builds"].append(pair[workers])
                hashes[workers] = tree_hashes(out)
            result["ratios"].append(pair[1]["seconds"] / pair[2]["seconds"])
        same = hashes.get(1) == hashes.get(2)
        result["identical"] = ("no builds (--repeat 0)" if not hashes else
                               f"all {len(hashes[1]):,} files identical (manifest.json included)"
                               if same else "DIFFERENT")  # fmt: skip
        result["load_after"] = " ".join(f"{v:.1f}" for v in os.getloadavg())
        if args.profile:
            child = run_measured([sys.executable, __file__, "--profile-child", str(recipe),
                                  "--profile", str(args.profile)], pin_one_cpu=True)  # fmt: skip
            result["profile"] = json.loads(child["stdout"].strip().splitlines()[-1])
        report(result)
        if args.json is not None:
            args.json.write_text(json.dumps(result, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
