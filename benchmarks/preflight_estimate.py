"""How good and how cheap the pre-flight estimate is (bearing_data/estimate.py), on the demo.

Default: for ``build recipes/demo.yaml``, then ``render``, ``augment --split all`` and
``publish --dry-run`` of that build, each as a CLI call in a child process: the estimate (files,
bytes, peak memory) beside what the step wrote (files and bytes it added under its output)
and the peak of the summed resident memory of the process tree (sampled every 50 ms), and the
time the estimate and check take in this process.

``--calibrate`` prints the measurements the estimate's constants come from: JPEG and PNG
bytes per pixel of the demo city's tiles by quality, and the memory per pixel of a synthetic
city (run it in a quiet moment; numbers in the constants' comments came from it).

Usage::

    PYTHONPATH=$PWD python benchmarks/preflight_estimate.py [--workers 2] [--calibrate]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path.cwd()


def _tree_rss(pid: int) -> int:
    """Summed resident bytes of ``pid`` and its descendants (from /proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        rss[int(entry)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo.extend(children.get(p, []))
    return total


def _run(*args: str) -> tuple[float, int]:
    """Run a CLI command; its wall time and the peak summed RSS of its process tree."""
    cmd = [sys.executable, "-c", "from bearing_data.cli import main; main()", *args]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    peak = 0

    def sample() -> None:
        nonlocal peak
        while proc.poll() is None:
            peak = max(peak, _tree_rss(proc.pid))
            time.sleep(0.05)

    watcher = threading.Thread(target=sample)
    watcher.start()
    _, err = proc.communicate()
    watcher.join()
    if proc.returncode:
        sys.exit(f"failed: {' '.join(args)}\n{err.decode()[-2000:]}")
    return time.perf_counter() - t0, peak


def _listing(root: Path) -> dict[str, tuple[int, int]]:
    """(inode, size) of every file: a file written again is moved into place (a new inode)."""
    return {str(p): (p.stat().st_ino, p.stat().st_size) for p in root.rglob("*") if p.is_file()}


def _compare(step: str, estimate: object, before: dict[str, tuple[int, int]],
             after: dict[str, tuple[int, int]], wall: float, peak: int) -> None:  # fmt: skip
    changed = {p: s for p, (ino, s) in after.items() if before.get(p, (0, 0))[0] != ino}
    est_files, est_bytes, est_mem = (getattr(estimate, k) for k in ("files", "bytes", "memory"))
    n = max(1, len(changed))
    print(
        f"{step:8s} files {len(changed):>7,} est {est_files:>7,} ({est_files / n:.2f}x)"
        f" | bytes {sum(changed.values()) / 1e6:8.1f} MB est {est_bytes / 1e6:8.1f} MB"
        f" ({est_bytes / max(1, sum(changed.values())):.2f}x) | peak RSS {peak / 1e6:7.1f} MB"
        f" est {est_mem / 1e6:7.1f} MB ({est_mem / max(1, peak):.2f}x) | {wall:.1f} s"
    )


def compare(workers: int) -> None:
    from bearing_data.estimate import estimate_build, preflight
    from bearing_data.parallel import Scheduler
    from bearing_data.publishing import PublishOptions
    from bearing_data.publishing.source import load_source
    from bearing_data.publishing.stage import publish_estimate
    from bearing_data.recipes import load_recipe

    sched = Scheduler(workers=workers)
    recipe = load_recipe(ROOT / "recipes/demo.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        t0 = time.perf_counter()
        for _ in range(100):
            est = estimate_build(recipe, sched)
            preflight(est, out)
        print(f"estimate_build + preflight of the demo: {(time.perf_counter() - t0) * 10:.2f} ms")
        w = str(workers)
        wall, peak = _run("build", "recipes/demo.yaml", "--out", str(out), "--workers", w)
        _compare("build", est, {}, _listing(out), wall, peak)
        for step, args in (
            ("render", ("render", str(out), "--workers", w)),
            ("augment", ("augment", str(out), "--split", "all", "--workers", w)),
        ):
            dry = subprocess.run(
                [sys.executable, "-c", "from bearing_data.cli import main; main()", *args,
                 "--dry-run"], capture_output=True, text=True, check=True,
            ).stdout  # fmt: skip
            print(f"         {dry.strip()}")
            before = _listing(out)
            wall, peak = _run(*args)
            est = _parse(dry)
            _compare(step, est, before, _listing(out), wall, peak)
        hub = Path(tmp) / "hub"
        opts = PublishOptions("a/b", scheduler=sched)
        est = publish_estimate(load_source(out), opts)
        wall, peak = _run("publish", str(out), "--repo-id", "a/b", "--dry-run", "--out", str(hub),
                          "--force", "--workers", w)  # fmt: skip
        _compare("publish", est, {}, _listing(hub), wall, peak)


class _Parsed:
    def __init__(self, files: int, nbytes: int, memory: int) -> None:
        self.files, self.bytes, self.memory = files, nbytes, memory


def _parse(line: str) -> _Parsed:
    """files, bytes and memory back from an estimate line (``1,234 files, 5.6 MB ...``)."""
    import re

    units = {"bytes": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12}
    files = int(re.search(r"([\d,]+) files", line).group(1).replace(",", ""))  # type: ignore[union-attr]
    b, bu = re.findall(r"([\d.]+) (bytes|kB|MB|GB|TB) on disk", line)[0]
    m, mu = re.findall(r"need ([\d.]+) (bytes|kB|MB|GB|TB)", line)[0]
    return _Parsed(files, int(float(b) * units[bu]), int(float(m) * units[mu]))


def calibrate() -> None:
    import numpy as np

    from bearing_data.io.codecs import encode_image
    from bearing_data.sources.synth.io import synthetic_city

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    city = synthetic_city("cal", seed=1, size=2048)
    _ = city.bgr
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"synthetic 2048 px city: {(peak - base) * 1024 / 2048**2:.1f} B/px over the imports")
    tiles = [np.ascontiguousarray(city.rgb[r : r + 256, c : c + 256])
             for r in range(0, 2048, 256) for c in range(0, 2048, 256)]  # fmt: skip
    for q in (50, 75, 85, 90, 95, 100):
        mean = np.mean([len(encode_image(t, "jpg", q)) for t in tiles])
        print(f"jpg q{q}: {mean:,.0f} B per 256 px tile = {mean / 65536:.3f} B/px")
    mean = np.mean([len(encode_image(t, "png", 95)) for t in tiles])
    print(f"png: {mean:,.0f} B per tile = {mean / 65536:.3f} B/px")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--calibrate", action="store_true")
    ns = parser.parse_args()
    calibrate() if ns.calibrate else compare(ns.workers)
