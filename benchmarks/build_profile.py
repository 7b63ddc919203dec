"""Where a build's time goes: one line per stage, from a profile of the build on one thread.

Usage::

    python benchmarks/build_profile.py [--recipe recipes/bearing-uav-90k.yaml]
        [--cities N] [--cities-from DATASET] [--workdir DIR] [--json OUT] [--keep-profile P]

The recipe's cities are written once as GeoTIFFs (as ``build_throughput.py --full`` does; not
timed), then ``build`` runs in this process on one thread (``Scheduler(workers=1,
threads=1)``, OpenCV on one thread) under ``cProfile`` with the thread's CPU clock as its
timer, so other jobs on a shared machine inflate the figures far less than wall time would.
The profile's functions are then summed into the build's stages (city load, tiling, pose
draw, warp, encode, JSON, file writes, hashing, journal, metadata.csv, manifest, commit, ...),
each line its CPU seconds, microseconds per sample and share of the whole. The profiler's
own cost per Python call is spread over the stages (most on the per-sample Python ones), so
read the shares, not the absolute figures, and time with ``build_throughput.py``. Also
printed: the CPU seconds of a fresh interpreter's imports (paid once by the build's process
and once by every worker process), and of one importing the CLI (what a command pays before
it starts its workers: ``build`` starts them before it imports the build).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from full_build import file_recipe  # noqa: E402

Key = tuple[str, int, str]

#: (stage, [(function, caller or None), ...]): the functions' cumulative time, counted only
#: when called from ``caller`` where one is named; "module:function" names, module relative
#: to bearing_data/. A stage lists the names of earlier versions of the code too, so one
#: table reads the same for old and new checkouts.
STAGES: list[tuple[str, list[tuple[str, str | None]]]] = [
    ("city load (GeoTIFF read)", [("build/ingest.py:ingest_city", None)]),
    ("tiling (tile JPEGs, rsi.tif)", [("build/tiling.py:tile_step", None)]),
    ("pixel cache for the workers", [("build/units.py:cache_pixels", None)]),
    ("pose draw", [("build/sampling.py:draw_poses", None)]),
    ("patch warp", [("build/rendering.py:warp_patch", "build/sampling.py:render_block")]),
    ("patch JPEG encode", [("io/codecs.py:encode_image", "build/sampling.py:render_block")]),
    ("sample JSON records", [("build/records.py:sample_record", None),
                             ("build/records.py:sample_records", None)]),
    ("JSON encode (orjson)", [("io/codecs.py:json_bytes", "build/sampling.py:render_block")]),
    ("metadata rows", [("build/records.py:metadata_row", None),
                       ("build/records.py:metadata_rows", None)]),
    ("file writes (open/write/close)", [("io/codecs.py:write_bytes", "io/staging.py:stage_file"),
                                        ("io/codecs.py:write_bytes", "io/staging.py:stage_files")]),
    ("sha256 of each file", [("io/codecs.py:of", "io/staging.py:stage_file"),
                             ("io/codecs.py:sha256_hex", "io/staging.py:stage_files")]),
    ("journal records", [("io/journal.py:record", "build/units.py:run_block_task")]),
    ("metadata.csv", [("build/pipeline.py:_collect", None)]),
    ("tiles.csv, blocks.csv", [("io/tables.py:table_to_csv", "build/pipeline.py:build")]),
    ("manifest (file list, JSON)", [("io/manifest.py:update_manifest", "build/pipeline.py:build")]),
    ("commit (move into place)", [("io/staging.py:commit", None)]),
]  # fmt: skip
#: Stages whose time is what is left of a function once the named stages inside it are
#: taken out: (stage, function, the stages inside it).
REMAINDERS: list[tuple[str, str, list[str]]] = [
    (
        "block geometry and sample loop",
        "build/sampling.py:render_block",
        ["pose draw", "patch warp", "patch JPEG encode", "sample JSON records",
         "JSON encode (orjson)", "metadata rows"],
    ),
    (
        "file path checks, folders",
        "io/journal.py:write_unit_files",
        ["file writes (open/write/close)", "sha256 of each file"],
    ),
]  # fmt: skip
#: The metadata.csv stage is _collect less the units that run inside it (inline).
INSIDE_COLLECT = "parallel.py:_finished"


def _find(stats: dict[Key, Any], name: str) -> list[Key]:
    module, func = name.split(":")
    suffix = os.sep + os.path.join("bearing_data", *module.split("/"))
    return [k for k in stats if k[2] == func and k[0].endswith(suffix)]


def _cum(stats: dict[Key, Any], name: str, caller: str | None = None) -> float:
    """Cumulative seconds of ``name`` (only its calls from ``caller`` when given)."""
    total = 0.0
    for key in _find(stats, name):
        if caller is None:
            total += stats[key][3]
        else:
            callers = set(_find(stats, caller))
            total += sum(v[3] for c, v in stats[key][4].items() if c in callers)
    return total


def stage_times(prof: pstats.Stats, total: float) -> dict[str, float]:
    """Seconds per stage, plus "other" (the rest of ``total``)."""
    stats: dict[Key, Any] = prof.stats  # type: ignore[attr-defined]
    out = {name: sum(_cum(stats, fn, caller) for fn, caller in alts) for name, alts in STAGES}
    out["metadata.csv"] -= _cum(stats, INSIDE_COLLECT)
    for name, fn, inside in REMAINDERS:
        out[name] = _cum(stats, fn) - sum(out[s] for s in inside)
    out["other (unit bookkeeping, results, tables, estimate)"] = total - sum(out.values())
    return out


def import_seconds(module: str = "bearing_data.build.pipeline") -> float:
    """CPU seconds of a fresh interpreter importing ``module``: the build (what each worker
    pays) or the CLI (what every command pays before it starts its workers)."""
    code = f"import {module}"
    t0 = os.times()
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
    t1 = os.times()
    return (t1.children_user - t0.children_user) + (t1.children_system - t0.children_system)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    ap.add_argument("--cities", type=int, default=0, help="only the first N cities (0: all)")
    ap.add_argument("--cities-from", type=Path, default=None, help="reuse this build's rsi.tif")
    ap.add_argument("--workdir", type=Path, default=None, help="default: system temp")
    ap.add_argument("--json", type=Path, default=None, help="save the stage seconds here")
    ap.add_argument("--keep-profile", type=Path, default=None, help="save the raw profile")
    args = ap.parse_args(argv)

    import cv2

    from bearing_data.build.pipeline import build_recipe_file
    from bearing_data.parallel import Scheduler

    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="bearing-profile-", dir=args.workdir))
    try:
        recipe = yaml.safe_load(args.recipe.read_text())
        if args.cities > 0:
            recipe["cities"] = recipe["cities"][: args.cities]
        print(f"cities of {args.recipe} as GeoTIFFs (not timed) ...", flush=True)
        recipe_path = file_recipe(recipe, work, args.cities_from)
        cv2.setNumThreads(1)
        os.sync()
        print("building on one thread under cProfile (thread CPU clock) ...", flush=True)
        prof = cProfile.Profile(time.thread_time)
        w0, c0 = time.perf_counter(), time.thread_time()
        prof.enable()
        report = build_recipe_file(
            recipe_path, work / "out", scheduler=Scheduler(workers=1, threads=1)
        )
        prof.disable()
        wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
        samples = sum(c.samples for c in report.cities)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    stats = pstats.Stats(prof)
    if args.keep_profile is not None:
        stats.dump_stats(args.keep_profile)
    stages = stage_times(stats, cpu)
    imports, cli_start = import_seconds(), import_seconds("bearing_data.cli")
    load = os.getloadavg()[0]
    lines = [
        f"build of {len(recipe['cities'])} cities from GeoTIFFs, one thread: {samples:,} samples, "
        f"{cpu:.1f} CPU s under the profiler ({wall:.1f} s wall), load {load:.2f}",
        f"  {'stage':<52}{'CPU s':>8}{'us/sample':>11}{'share':>8}",
    ]
    for name, sec in stages.items():
        lines.append(f"  {name:<52}{sec:>8.2f}{sec / samples * 1e6:>11.1f}{sec / cpu:>8.1%}")
    lines.append(f"  {'imports of a fresh interpreter (each worker too)':<52}{imports:>8.2f}")
    lines.append(f"  {'CLI start-up (a fresh interpreter: bearing_data.cli)':<52}{cli_start:>8.2f}")
    print("\n".join(lines))
    if args.json is not None:
        summary = {"samples": samples, "cpu_s": cpu, "wall_s": wall, "load": load,
                   "imports_cpu_s": imports, "cli_start_cpu_s": cli_start,
                   "stages": stages}  # fmt: skip
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
