"""A large orthophoto in: `cities` on a 32,768 x 32,768 px source, a build of 16 of its cities,
peak memory of the whole build and per-city ingest time, at 0.25 m and at the 0.5 m level.

Usage (from the repository root)::

    PYTHONPATH=$PWD python benchmarks/large_source.py [--json out.json] [--keep]
    PYTHONPATH=$PWD python benchmarks/large_source.py --file-px 2048   # a quick, small run
    PYTHONPATH=$PWD python benchmarks/large_source.py --file-px 2048 --write-source ortho/

Steps (everything in a temporary folder on /tmp, removed at the end unless --keep):

1. Write the source (not timed): a VRT over 4 x 4 GeoTIFFs of 8192 x 8192 px (RGB, tiled 512,
   DEFLATE, overviews 2..64, nodata 0), textured (a periodic pattern plus noise, never
   constant), in EPSG:2154 (Lambert-93, as French orthophotos) at 0.25 m near Paris. A
   triangle in the south-east is nodata, as at the edge of an orthophoto's footprint.
2. ``bearing-data cities SOURCE --size-m 1024 --gsd 0.25`` (UTM 31N grid); 16 of the kept
   cities, spread over the source, go into the build recipe (``sampling.per_block: 1``: the
   measure is the ingest, not the sampling).
3. Per-city ingest (``sources.warp.load_warped_city``: window read + reprojection, cubic at
   0.25 m, average from the first overview at 0.5 m) in a child process pinned to one CPU:
   wall and CPU seconds per city.
4. ``bearing-data build`` of the 16 cities in a child process (all cores): peak RSS of the
   whole process tree (psutil sampling every 20 ms, summed over the tree) and the largest
   single process (``wait4`` rusage), then ``bearing-data validate``. Again with ``--gsd 0.5``.

Targets (issue 16): peak RSS of the build < 1.2 GB (the source decodes to 3.2 GB); per-city
ingest <= 3 s on one core.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
import yaml
from affine import Affine
from pyproj import CRS
from rasterio.enums import Resampling
from rasterio.windows import Window

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-c", "from bearing_data.cli import main; main()"]
SOURCE_CRS = "EPSG:2154"
ORIGIN = (648_000.0, 6_866_000.0)  # north-west corner, Lambert-93 (Paris)
COLOURS = ("Red", "Green", "Blue")


def write_tile(path: Path, n: int, row0: int, col0: int, total: int, gsd: float) -> None:
    """One n x n px file of the mosaic: texture over 1..255, 0 (nodata) south-east of the cut."""
    rng = np.random.default_rng([row0, col0])
    tf = Affine(gsd, 0, ORIGIN[0] + col0 * gsd, 0, -gsd, ORIGIN[1] - row0 * gsd)
    profile = dict(driver="GTiff", width=n, height=n, count=3, dtype="uint8", crs=SOURCE_CRS,
                   transform=tf, tiled=True, blockxsize=512, blockysize=512, compress="DEFLATE",
                   predictor=2, zlevel=1, nodata=0, bigtiff="IF_SAFER")  # fmt: skip
    gx = col0 + np.arange(n)
    strip = min(n, 512)
    part = path.with_name(path.name + ".part")  # renamed when complete: a rerun skips it
    with rasterio.Env(GDAL_NUM_THREADS="ALL_CPUS"), rasterio.open(part, "w", **profile) as ds:
        for r in range(0, n, strip):
            gy = row0 + r + np.arange(strip)
            out = np.empty((3, strip, n), np.uint8)
            for b in range(3):
                wave = np.outer(np.cos(gy / (31.0 + 7 * b)), np.sin(gx / (47.0 + 5 * b)))
                noise = rng.integers(0, 48, (strip, n), dtype=np.uint8)
                out[b] = (100 + 60 * wave).astype(np.uint8) + noise
            cut = (gx[None, :] + gy[:, None]) > 1.6 * total
            out[:, cut] = 0
            ds.write(out, window=Window(0, r, n, strip))
        ds.colorinterp = [rasterio.enums.ColorInterp[c.lower()] for c in COLOURS]
        ds.build_overviews(overview_factors(n), Resampling.average)
    os.replace(part, path)


def overview_factors(n: int) -> list[int]:
    """The overview factors of an n px file (down to 64 px)."""
    return [f for f in (2, 4, 8, 16, 32, 64) if n // f >= 64]


def write_source(folder: Path, per_side: int, file_px: int, gsd: float) -> Path:
    """The per_side x per_side mosaic and its VRT (written by hand: the same as gdalbuildvrt)."""
    total = per_side * file_px
    sources: list[tuple[str, int, int]] = []
    for i in range(per_side):
        for j in range(per_side):
            name = f"ortho_{i}_{j}.tif"
            if not (folder / name).exists():
                write_tile(folder / name, file_px, i * file_px, j * file_px, total, gsd)
            sources.append((name, j * file_px, i * file_px))
    bands = []
    for b, colour in enumerate(COLOURS, start=1):
        srcs = "".join(
            f'<SimpleSource><SourceFilename relativeToVRT="1">{n}</SourceFilename>'
            f"<SourceBand>{b}</SourceBand>"
            f'<SourceProperties RasterXSize="{file_px}" RasterYSize="{file_px}" DataType="Byte" '
            f'BlockXSize="512" BlockYSize="512"/>'
            f'<SrcRect xOff="0" yOff="0" xSize="{file_px}" ySize="{file_px}"/>'
            f'<DstRect xOff="{x}" yOff="{y}" xSize="{file_px}" ySize="{file_px}"/>'
            "</SimpleSource>\n"
            for n, x, y in sources
        )
        bands.append(f'<VRTRasterBand dataType="Byte" band="{b}"><NoDataValue>0</NoDataValue>'
                     f"<ColorInterp>{colour}</ColorInterp>\n{srcs}</VRTRasterBand>")  # fmt: skip
    wkt = CRS.from_string(SOURCE_CRS).to_wkt()
    vrt = (
        f'<VRTDataset rasterXSize="{total}" rasterYSize="{total}"><SRS>{wkt}</SRS>'
        f"<GeoTransform>{ORIGIN[0]}, {gsd}, 0, {ORIGIN[1]}, 0, {-gsd}</GeoTransform>\n"
        + "\n".join(bands)
        # virtual overviews from the files' own (as gdaladdo on the VRT would give): without
        # them a VRT of many files reports none and a downsampling warp reads full resolution
        + f'<OverviewList resampling="average">{" ".join(map(str, overview_factors(file_px)))}'
        + "</OverviewList>\n</VRTDataset>\n"
    )
    path = folder / "ortho.vrt"
    path.write_text(vrt)
    return path


class PeakRss:
    """The peak of the summed RSS of a process and its descendants, sampled every 20 ms (and
    the CPU seconds of each process, ``cpus``, the first one's in ``cpu``, at the last sample)."""

    def __init__(self, pid: int) -> None:
        import psutil

        self.proc, self.peak, self._stop = psutil.Process(pid), 0, threading.Event()
        self.cpu, self.cpus = 0.0, {}
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import psutil

        while not self._stop.is_set():
            try:
                procs = [self.proc, *self.proc.children(recursive=True)]
                total = 0
                for p in procs:
                    with contextlib.suppress(psutil.Error):
                        total += p.memory_info().rss
                self.peak = max(self.peak, total)
                for p in procs:
                    with contextlib.suppress(psutil.Error):
                        t = p.cpu_times()
                        self.cpus[p.pid] = t.user + t.system
                self.cpu = self.cpus.get(self.proc.pid, self.cpu)
            except psutil.Error:
                return
            time.sleep(0.02)

    def stop(self) -> int:
        self._stop.set()
        self._thread.join()
        return self.peak


def run_measured(
    cmd: list[str], *, pin_one_cpu: bool = False, env: dict[str, str] | None = None
) -> dict[str, Any]:
    """Run a child process; its wall time, tree peak RSS (MB), largest process (MB, from
    ``wait4``: the child and its reaped descendants), stdout and stderr."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "250", **(env or {})}
    pre = (lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})) if pin_one_cpu else None
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=fo, stderr=fe, text=True, preexec_fn=pre)
        sampler = PeakRss(proc.pid)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        peak = sampler.stop()
        driver_cpu, cpus = sampler.cpu, sorted(sampler.cpus.values(), reverse=True)
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read(), fe.read()
    if proc.returncode:
        raise SystemExit(f"{' '.join(cmd[3:])} failed:\n{err}")
    cpu = usage.ru_utime + usage.ru_stime  # the child and the descendants it reaped
    return {"seconds": seconds, "tree_peak_mb": peak / 2**20, "driver_cpu_s": driver_cpu,
            "cpu_s": cpu, "sys_s": usage.ru_stime, "process_cpu_s": cpus,
            "max_process_mb": usage.ru_maxrss / 1024, "stdout": out, "stderr": err}  # fmt: skip


def ingest_child(recipe_path: Path, gsd: float) -> None:
    """(In the child) time load_warped_city for every city of the recipe; print JSON."""
    import resource

    from bearing_data.recipes import load_recipe
    from bearing_data.sources.warp import load_warped_city

    recipe = load_recipe(recipe_path).with_gsd(gsd)
    rows = []
    for spec in recipe.cities:
        assert spec.warp is not None
        assert spec.image is not None
        t0, c0 = time.perf_counter(), time.process_time()
        city = load_warped_city(spec.images or (spec.image,), spec.id, spec.warp,
                                tile_size=recipe.grid.tile_size, nodata=recipe.nodata)  # fmt: skip
        rows.append({"city": spec.id, "seconds": time.perf_counter() - t0,
                     "cpu_seconds": time.process_time() - c0,
                     "px": list(city.rgb.shape[:2]),
                     "overview_levels": city.target["overview_levels"]})  # fmt: skip
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"cities": rows, "peak_mb": peak, "cpus": sorted(os.sched_getaffinity(0))}))


def pick(recipe: dict[str, Any], n: int) -> dict[str, Any]:
    """The recipe with n of its cities, spread evenly over the kept windows."""
    cities = recipe["cities"]
    idx = sorted({round(i) for i in np.linspace(0, len(cities) - 1, min(n, len(cities)))})
    return {**recipe, "cities": [cities[i] for i in idx], "sampling": {"per_block": 1}}


def level(work: Path, recipe: Path, gsd: float, validate: bool) -> dict[str, Any]:
    """Ingest timing (one CPU) and the measured build (+ validate) at one gsd."""
    ingest = run_measured([sys.executable, __file__, "--ingest-child", str(recipe),
                           "--gsd", str(gsd)], pin_one_cpu=True)  # fmt: skip
    times = json.loads(ingest["stdout"].strip().splitlines()[-1])
    out = work / f"ds_{gsd:g}"
    build = run_measured([*CLI, "build", str(recipe), "--out", str(out), "--gsd", str(gsd)])
    row: dict[str, Any] = {"gsd": gsd, "ingest": times, "build": {k: v for k, v in build.items()
                           if k not in ("stdout", "stderr")}}  # fmt: skip
    row["build"]["summary"] = build["stderr"].strip().splitlines()[-1]
    if validate:
        check = run_measured([*CLI, "validate", str(out)])
        text = (check["stderr"] + check["stdout"]).strip().splitlines()
        row["validate"] = {"seconds": check["seconds"], "summary": text[-1]}
    shutil.rmtree(out)
    return row


def report(result: dict[str, Any]) -> None:
    s = result["source"]
    made = "given (--source)" if s["write_s"] is None else f"written in {s['write_s']:.0f} s"
    print(f"source     : {s['px']} x {s['px']} px ({s['files']} files), {s['gsd']} m, "
          f"{s['decoded_gb']:.1f} GB decoded, {s['disk_mb']:.0f} MB on disk; {made}")  # fmt: skip
    c = result["cities"]
    print(f"cities     : {c['summary']} ({c['seconds']:.1f} s, peak {c['tree_peak_mb']:.0f} MB)")
    print(f"built      : {result['built']} cities; load average {result['load']}")
    head = ("gsd m", "city px", "ingest s (mean/max)", "ingest CPU s", "build s",
            "build peak RSS MB (tree / 1 proc)", "validate")  # fmt: skip
    print(" | ".join(head))
    for r in result["levels"]:
        ing = r["ingest"]["cities"]
        wall = [x["seconds"] for x in ing]
        cpu = [x["cpu_seconds"] for x in ing]
        b = r["build"]
        val = r.get("validate", {}).get("summary", "-")
        print(f"{r['gsd']:g} | {ing[0]['px'][0]} | {np.mean(wall):.2f} / {max(wall):.2f} | "
              f"{np.mean(cpu):.2f} | {b['seconds']:.0f} | {b['tree_peak_mb']:.0f} / "
              f"{b['max_process_mb']:.0f} | {val}")  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-side", type=int, default=4, help="files per side of the mosaic")
    parser.add_argument("--file-px", type=int, default=8192, help="pixels per side of a file")
    parser.add_argument("--gsd", type=float, default=0.25, help="source metres per pixel")
    parser.add_argument("--cities", type=int, default=16, help="cities to build")
    parser.add_argument("--size-m", type=float, default=1024.0)
    parser.add_argument("--levels", default="0.25,0.5", help="city gsds to measure")
    parser.add_argument("--no-validate", action="store_true")
    parser.add_argument("--json", type=Path, help="write the figures here as JSON")
    parser.add_argument("--keep", type=Path, help="keep the source and recipes in this folder")
    parser.add_argument("--write-source", type=Path, help="only write the source into this folder")
    parser.add_argument("--source", type=Path, help="measure this VRT (from --write-source)")
    parser.add_argument("--ingest-child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.ingest_child is not None:
        ingest_child(args.ingest_child, args.gsd)
        return 0
    if args.write_source is not None:
        args.write_source.mkdir(parents=True, exist_ok=True)
        print(write_source(args.write_source, args.per_side, args.file_px, args.gsd))
        return 0

    work = Path(tempfile.mkdtemp(prefix="bd-large-", dir="/tmp"))
    try:
        t0 = time.perf_counter()
        vrt = args.source or write_source(work, args.per_side, args.file_px, args.gsd)
        with rasterio.open(vrt) as ds:
            px = ds.width
        tifs = list(vrt.parent.glob("*.tif"))
        disk = sum(p.stat().st_size for p in tifs) / 2**20
        source = {"px": px, "files": len(tifs), "gsd": args.gsd, "disk_mb": disk,
                  "decoded_gb": 3 * px * px / 1e9,
                  "write_s": None if args.source else time.perf_counter() - t0}  # fmt: skip
        every = work / "cities.yaml"
        first = args.levels.split(",")[0]
        planned = run_measured([*CLI, "cities", str(vrt), "--size-m", str(args.size_m),
                                "--gsd", first, "--out", str(every)])  # fmt: skip
        chosen = pick(yaml.safe_load(every.read_text()), args.cities)
        recipe = work / "recipe.yaml"
        recipe.write_text(yaml.safe_dump(chosen, sort_keys=False, default_flow_style=None))
        result: dict[str, Any] = {
            "source": source,
            "cities": {
                "seconds": planned["seconds"],
                "tree_peak_mb": planned["tree_peak_mb"],
                "summary": planned["stderr"].strip().splitlines()[-1],
            },
            "built": len(chosen["cities"]),
            "levels": [],
        }
        for g in (float(v) for v in args.levels.split(",")):
            result["levels"].append(level(work, recipe, g, not args.no_validate))
        result["load"] = " ".join(f"{v:.1f}" for v in os.getloadavg())
        report(result)
        if args.json is not None:
            args.json.write_text(json.dumps(result, indent=1))
        if args.keep is not None:
            args.keep.mkdir(parents=True, exist_ok=True)
            for p in work.iterdir():
                if p.is_file():
                    shutil.copy2(p, args.keep / p.name)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if all(math.isfinite(r["build"]["tree_peak_mb"]) for r in result["levels"]) else 1


if __name__ == "__main__":
    sys.exit(main())
