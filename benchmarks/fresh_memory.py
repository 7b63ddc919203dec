"""What the first touch of memory costs on this machine: writing new files (page cache) and
filling new anonymous memory, fresh and recycled, in CPU seconds per GB.

Usage (from the repository root)::

    python benchmarks/fresh_memory.py                      # 512 MB, 4 rounds, in /tmp
    python benchmarks/fresh_memory.py --mb 1024 --rounds 3 --dir /tmp/probe --json m.json

A build writes every output file into the page cache (the 90k build: 3 GB), and the kernel
takes the pages for it from its free memory. On a virtual machine whose balloon driver reports
free memory to the host (virtio-balloon ``VIRTIO_BALLOON_F_REPORTING``, feature bit 5), the host
takes those pages back, and the guest's next touch of each one waits for the host to supply it
again. That cost lands in the kernel time (``sys``) of whoever touches the page, and it moves
with how much of the guest's free memory the host has taken back, which no build controls.

Each round writes ``--mb`` MB into new files in 1 MiB calls (as ``io.codecs.write_bytes``
does), deletes them, then fills a new ``--mb`` MB numpy array (one write per 4 KiB page) and
frees it; each step's CPU seconds (the thread's, kernel included) per GB. The first round finds
the machine as it is; later rounds find the pages the previous round freed a moment before.
It also prints the balloon's features, the kernel's page-reporting parameters where it has
them, and the free memory before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CHUNK = 1 << 20
REPORTING_BIT = 5  # VIRTIO_BALLOON_F_REPORTING
BALLOON_DEVICE = "0x0005"


def balloon() -> str:
    """The virtio balloon's free-page-reporting feature, or that there is no balloon."""
    for dev in sorted(Path("/sys/bus/virtio/devices").glob("*")):
        try:
            if (dev / "device").read_text().strip() != BALLOON_DEVICE:
                continue
            bits = (dev / "features").read_text().strip()
        except OSError:
            continue
        on = len(bits) > REPORTING_BIT and bits[REPORTING_BIT] == "1"
        return f"virtio balloon {dev.name}: free page reporting {'on' if on else 'off'}"
    return "no virtio balloon"


def reporting_parameters() -> dict[str, str]:
    """``/sys/module/page_reporting/parameters``, where this kernel has them."""
    folder = Path("/sys/module/page_reporting/parameters")
    out = {}
    for p in sorted(folder.glob("*")) if folder.is_dir() else []:
        try:
            out[p.name] = p.read_text().strip()
        except OSError:
            continue
    return out


def mem_free_mb() -> float:
    """MemFree of /proc/meminfo in MB (0 where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemFree:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def write_files(folder: Path, mb: int) -> float:
    """CPU seconds to write ``mb`` MB into new 32 MB files in 1 MiB calls."""
    data = np.random.default_rng(0).integers(0, 256, CHUNK, dtype=np.uint8).tobytes()
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    c0 = time.thread_time()
    for i in range(max(1, mb // 32)):
        fd = os.open(folder / f"f{i:04d}", flags, 0o644)
        try:
            for _ in range(32):
                os.write(fd, data)
        finally:
            os.close(fd)
    return time.thread_time() - c0


def fill_anonymous(mb: int) -> float:
    """CPU seconds to touch every page of a new ``mb`` MB array."""
    c0 = time.thread_time()
    a = np.empty(mb << 20, dtype=np.uint8)
    a[::4096] = 1
    seconds = time.thread_time() - c0
    del a
    return seconds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=int, default=512, help="MB per step")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--dir", type=Path, default=None, help="where to write (default: /tmp)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    if args.mb < 32 or args.rounds < 1:
        ap.error("--mb must be at least 32 and --rounds at least 1")
    base = args.dir or Path(tempfile.gettempdir())
    base.mkdir(parents=True, exist_ok=True)
    print(balloon())
    params = reporting_parameters()
    if params:
        print("page reporting: " + ", ".join(f"{k}={v}" for k, v in params.items()))
    result: dict[str, Any] = {"balloon": balloon(), "page_reporting": params,
                              "mem_free_mb_before": mem_free_mb(), "rounds": []}  # fmt: skip
    gb = args.mb / 1024
    print(f"free memory {result['mem_free_mb_before']:.0f} MB; {args.mb} MB per step")
    print("| round | write new files (CPU s/GB) | touch a new array (CPU s/GB) |")
    print("|---|---|---|")
    for i in range(args.rounds):
        folder = Path(tempfile.mkdtemp(prefix="bd-fresh-", dir=base))
        try:
            w = write_files(folder, args.mb) / gb
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        a = fill_anonymous(args.mb) / gb
        result["rounds"].append({"write_cpu_s_per_gb": w, "anon_cpu_s_per_gb": a})
        print(f"| {i + 1} | {w:.2f} | {a:.2f} |", flush=True)
    result["mem_free_mb_after"] = mem_free_mb()
    print(f"free memory after {result['mem_free_mb_after']:.0f} MB")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
