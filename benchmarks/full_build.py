"""``build_throughput.py --full``: the four-city 90k build from existing city images, timed for
one worker on one thread, one worker (its default threads), two workers and Dask with two
local workers, in one run.

1. The recipe's cities (default ``recipes/bearing-uav-90k.yaml``: four synthetic 4096 px
   cities) are written once as GeoTIFFs (``--cities-from DATASET`` reuses the ``rsi.tif`` of an
   earlier build instead). Not timed: the target is the build *from existing city images*.
2. A recipe naming those files is built by ``bearing-data build`` in a child process for each
   configuration; the wall time of the child, the CPU seconds of its whole process tree
   (user + system, the workers included), samples/s and the peak memory of the whole
   process tree (the child and its workers, from /proc: the sum of
   resident set sizes, and the sum of proportional set sizes, which counts pages the
   processes share once) are recorded (sampled twice a second: the reading itself costs CPU).
3. The manifests of all runs must list the same files with the same sha256 (byte-identical
   output), and the targets are checked: 2 workers <= 30 s (issue 19; earlier 120 s),
   2 workers >= 1.7x one worker on one thread (``BEARING_DATA_THREADS=1``: one core, the
   baseline a scaling needs), peak memory with 2 workers < 2 GB.

``--baseline CHECKOUT --repeat N`` compares this checkout with another one (an older commit's
worktree) in the same run instead: the "2 workers" build (or ``--config NAME``) with the
baseline's code (``PYTHONPATH=CHECKOUT``) and with this checkout's, alternately, N times each,
baseline first; prints every run, the medians, and checks issue 19's target on them: this
checkout's median <= 30 s, its median peak RSS and PSS no higher than the baseline's highest
run (a tree's peak moves by about 10 MB between runs of the same code), and the same files
with the same sha256 as the baseline's.

``--cities N`` builds only the recipe's first N cities and ``--border`` sets
``sampling.border``; such a variant is timed and compared the same way, without issue 19's
30 s check (its target is the four-city recipe as it is).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
#: name, `bearing-data build` options, extra environment. "1 worker, 1 thread" is the
#: one-core baseline the scaling is measured against; "1 worker" is what `--workers 1` does
#: by default (its blocks on one thread per core, see Scheduler.lanes).
CONFIGS: list[tuple[str, list[str], dict[str, str]]] = [
    ("1 worker, 1 thread", ["--workers", "1"], {"BEARING_DATA_THREADS": "1"}),
    ("1 worker", ["--workers", "1"], {}),
    ("2 workers", ["--workers", "2"], {}),
    ("dask, 2 workers", ["--workers", "2", "--scheduler", "dask"], {}),
]
CLI = "import sys; from bearing_data.cli import main; sys.argv[0] = 'bearing-data'; main()"


def _children(pid: int) -> list[int]:
    """``pid`` and all its descendants (from /proc)."""
    parents: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        parents.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(parents.get(p, []))
    return out


def _memory_kb(pids: list[int]) -> tuple[int, int]:
    """Summed RSS and PSS (kB) of ``pids``."""
    rss = pss = 0
    for p in pids:
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Rss:"):
                    rss += int(line.split()[1])
                elif line.startswith("Pss:"):
                    pss += int(line.split()[1])
        except OSError:
            continue
    return rss, pss


def run_build(
    recipe: Path, out: Path, options: list[str], env: dict[str, str] | None = None
) -> dict[str, Any]:
    """One ``bearing-data build`` in a child process: wall time and peak tree memory. The
    child runs in ``out``'s parent folder: ``python -c`` puts its working folder first on
    ``sys.path``, so run from a checkout it would import that checkout's code whatever
    ``PYTHONPATH`` says (and a ``--baseline`` run would time this checkout twice)."""
    recipe, out = recipe.resolve(), out.resolve()
    cmd = [sys.executable, "-c", CLI, "build", str(recipe), "--out", str(out), *options]
    peak = {"rss": 0, "pss": 0}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, **(env or {})},
        cwd=out.parent,
    )

    def sample() -> None:
        while proc.poll() is None:
            rss, pss = _memory_kb(_children(proc.pid))
            peak["rss"], peak["pss"] = max(peak["rss"], rss), max(peak["pss"], pss)
            time.sleep(0.5)  # reading smaps_rollup is not free: sample twice a second

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    text, _ = proc.communicate()
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    sys_s = r1.ru_stime - r0.ru_stime  # the kernel's share: see fresh_memory.py
    cpu = (r1.ru_utime - r0.ru_utime) + sys_s  # the child and its workers
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"build failed ({' '.join(options)}):\n{text.decode()[-2000:]}")
    manifest = json.loads((out / "manifest.json").read_text())
    samples = int(manifest["counts"]["metadata"])
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "sys_s": sys_s,
        "samples": samples,
        "samples_per_s": samples / wall,
        "peak_rss_mb": peak["rss"] / 1024,
        "peak_pss_mb": peak["pss"] / 1024,
        "files": manifest["files"],
        "log_tail": text.decode().strip().splitlines()[-1],
    }


def write_cities(recipe: dict[str, Any], folder: Path, cities_from: Path | None) -> list[Path]:
    """The recipe's cities as GeoTIFF files in ``folder`` (made once, reused afterwards)."""
    from bearing_data.sources.city import write_geotiff
    from bearing_data.sources.synth.io import synthetic_city

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for c in recipe["cities"]:
        path = folder / f"{c['id']}.tif"
        if not path.is_file():
            if cities_from is not None:
                shutil.copyfile(cities_from / "cities" / c["id"] / "rsi.tif", path)
            else:
                s = c["synthetic"]
                print(f"  synthesising {c['id']} (not timed) ...", flush=True)
                city = synthetic_city(
                    c["id"], seed=s["seed"], size=s["size"], gsd=s["gsd"], center=s["center"]
                )
                write_geotiff(path, city.rgb, city.georef, valid=city.valid)
        paths.append(path)
    return paths


def file_recipe(recipe: dict[str, Any], work: Path, cities_from: Path | None) -> Path:
    """``recipe`` (modified in place) naming its cities' GeoTIFFs in ``work``/cities instead of
    their synthetic sources (:func:`write_cities`), written to ``work``/recipe.yaml."""
    paths = write_cities(recipe, work / "cities", cities_from)
    for c, p in zip(recipe["cities"], paths, strict=True):
        c.pop("synthetic", None)
        c["image"] = str(p)
    recipe_path = work / "recipe.yaml"
    recipe_path.write_text(yaml.safe_dump(recipe, sort_keys=False))
    return recipe_path


def _peak_check(what: str, new: float, old: float, baseline: list[float]) -> tuple[str, bool]:
    """Whether this checkout's median peak ``new`` is no higher than the baseline's highest
    run: a tree's peak, sampled twice a second, moves by about 10 MB between runs of the
    same code, so a median a fraction of a MB above the baseline's (``old``) says nothing
    (with one run each this is the strict comparison)."""
    text = (f"median peak {what} not higher: {new:.1f} MB against {old:.1f} "
            f"(the baseline's runs {min(baseline):.1f}-{max(baseline):.1f})")  # fmt: skip
    return text, new <= max(baseline)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="build_throughput.py --full", description=__doc__)
    ap.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    ap.add_argument("--cities-from", type=Path, default=None, help="reuse this build's rsi.tif")
    ap.add_argument("--workdir", type=Path, default=None, help="default: system temp")
    ap.add_argument("--json", type=Path, default=None, help="save the results to this file")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask run")
    ap.add_argument("--baseline", type=Path, default=None, help="checkout to compare with")
    ap.add_argument("--repeat", type=int, default=3, help="with --baseline: runs of each")
    ap.add_argument("--config", default="2 workers", help="with --baseline: the run to compare")
    ap.add_argument("--cities", type=int, default=None, help="only the recipe's first N cities")
    ap.add_argument(
        "--border", choices=["constant", "reflect"], default=None, help="sampling.border to use"
    )
    args = ap.parse_args(argv)

    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="bearing-full-", dir=args.workdir))
    recipe = yaml.safe_load(args.recipe.read_text())
    if args.cities is not None:
        recipe["cities"] = recipe["cities"][: args.cities]
    if args.border is not None:
        recipe.setdefault("sampling", {})["border"] = args.border
    # issue 19's targets are for the recipe as it is: a variant is timed and compared only
    args.variant = args.cities is not None or args.border is not None
    print(f"cities of {args.recipe} as GeoTIFFs in {work / 'cities'} ...", flush=True)
    recipe_path = file_recipe(recipe, work, args.cities_from)
    n_cities = len(recipe["cities"])

    if args.baseline is not None:
        try:
            return compare(args, recipe_path, work)
        finally:
            shutil.rmtree(work, ignore_errors=True)
    configs = [c for c in CONFIGS if not (args.no_dask and "dask" in c[0])]
    results: dict[str, dict[str, Any]] = {}
    try:
        for name, options, env in configs:
            print(f"building with {name} ...", flush=True)
            out = work / name.replace(" ", "_").replace(",", "")
            os.sync()  # the write-back of the previous files must not run during this build
            time.sleep(1.0)
            results[name] = run_build(recipe_path, out, options, env)
            shutil.rmtree(out)
            r = results[name]
            print(
                f"  {r['wall_s']:.1f} s ({r['cpu_s']:.1f} CPU s, {r['sys_s']:.1f} of them in the "
                f"kernel), {r['samples_per_s']:.0f} "
                "samples/s, peak "
                f"{r['peak_rss_mb']:.0f} MB RSS / {r['peak_pss_mb']:.0f} MB PSS",
                flush=True,
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)

    ref = results[configs[0][0]]["files"]
    identical = all(r["files"] == ref for r in results.values())
    one, two = results["1 worker, 1 thread"], results["2 workers"]
    speedup = one["wall_s"] / two["wall_s"]
    load = os.getloadavg()[0]
    lines = [
        f"{n_cities}-city build from existing images: {one['samples']:,} samples, "
        f"{len(ref):,} files, {os.cpu_count()} cores, load {load:.2f}",
        "",
        "| run | wall (s) | CPU (s) | samples/s | speed-up | peak RSS (MB) | peak PSS (MB) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines.append(
            f"| {name} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['samples_per_s']:.0f} | "
            f"{one['wall_s'] / r['wall_s']:.2f}x | {r['peak_rss_mb']:.0f} | "
            f"{r['peak_pss_mb']:.0f} |"
        )
    checks = [("byte-identical output (every file's sha256)", identical)]
    if not args.variant:
        checks += [
            (f"2 workers <= 30 s (issue 19): {two['wall_s']:.1f} s", two["wall_s"] <= 30),
            (f"2 workers >= 1.7x one worker on one thread: {speedup:.2f}x", speedup >= 1.7),
            (f"peak memory with 2 workers < 2 GB: {two['peak_pss_mb']:.0f} MB PSS, "
             f"{two['peak_rss_mb']:.0f} MB RSS", two["peak_rss_mb"] < 2048),
        ]  # fmt: skip
    lines += ["", *(f"{'PASS' if ok else 'FAIL'}  {text}" for text, ok in checks)]
    print("\n".join(lines))
    if args.json is not None:
        for r in results.values():
            r.pop("files")
        summary = {"results": results, "speedup": speedup, "identical": identical, "load": load}
        args.json.write_text(json.dumps(summary, indent=2))
    return 0 if all(ok for _, ok in checks) else 1


def compare(args: argparse.Namespace, recipe: Path, work: Path) -> int:
    """``--baseline``: one configuration, the baseline checkout's code and this one's in turn."""

    name, options, env = next(c for c in CONFIGS if c[0] == args.config)
    checkouts = {"baseline": args.baseline.resolve(), "this": REPO}
    runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "this": []}
    files: dict[str, Any] = {}
    for tag, code in checkouts.items():  # what a child really imports, where the builds run
        found = subprocess.run(
            [sys.executable, "-c", "import bearing_data; print(bearing_data.__file__)"],
            env={**os.environ, "PYTHONPATH": str(code)}, cwd=work, capture_output=True,
            text=True, check=True,
        ).stdout.strip()  # fmt: skip
        if not Path(found).resolve().is_relative_to(code):
            raise SystemExit(f"the {tag} runs would import {found}, not the code in {code}")
        print(f"  {tag}: {Path(found).parent}")
    for i in range(args.repeat):
        for tag, code in checkouts.items():
            out = work / f"{tag}{i}"
            os.sync()
            time.sleep(1.0)
            r = run_build(recipe, out, options, {**env, "PYTHONPATH": str(code)})
            shutil.rmtree(out)
            files.setdefault(tag, r.pop("files"))
            runs[tag].append(r)
            mem = f"{r['peak_rss_mb']:.0f} MB RSS / {r['peak_pss_mb']:.0f} MB PSS"
            print(f"  {tag:8s} run {i + 1}: {r['wall_s']:.1f} s ({r['cpu_s']:.1f} CPU s, "
                  f"{r['sys_s']:.1f} in the kernel), "
                  f"peak {mem}", flush=True)  # fmt: skip
    med = {tag: {k: statistics.median(r[k] for r in rs) for k in
                 ("wall_s", "cpu_s", "sys_s", "peak_rss_mb", "peak_pss_mb")}
           for tag, rs in runs.items()}  # fmt: skip
    print(f"\n{name}, {args.repeat} runs each, alternating, baseline {checkouts['baseline']}; "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    print(
        "| code | wall (s) | CPU (s) | kernel CPU (s) | peak RSS (MB) | peak PSS (MB) | "
        "every run's wall (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for tag, m in med.items():
        walls = ", ".join(f"{r['wall_s']:.1f}" for r in runs[tag])
        print(f"| {tag} (median) | {m['wall_s']:.1f} | {m['cpu_s']:.1f} | {m['sys_s']:.1f} | "
              f"{m['peak_rss_mb']:.0f} | {m['peak_pss_mb']:.0f} | {walls} |")  # fmt: skip
    new = med["this"]
    checks = [
        ("the same files as the baseline's (every sha256)", files["this"] == files["baseline"]),
        *(
            _peak_check(what, new[key], med["baseline"][key], [r[key] for r in runs["baseline"]])
            for what, key in (("RSS", "peak_rss_mb"), ("PSS", "peak_pss_mb"))
        ),
    ]
    if not args.variant:
        checks.insert(1, (f"median wall <= 30 s (issue 19): {new['wall_s']:.1f} s",
                          new["wall_s"] <= 30))  # fmt: skip
    print("\n".join(f"{'PASS' if ok else 'FAIL'}  {text}" for text, ok in checks))
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": runs, "medians": med}, indent=2))
    return 0 if all(ok for _, ok in checks) else 1
