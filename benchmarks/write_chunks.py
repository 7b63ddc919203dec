"""CPU seconds of writing a large file in one ``write`` call against ``codecs.write_bytes``'
chunked calls (``WRITE_CHUNK``), and by the size of each call.

Usage (from the repository root, ``PYTHONPATH=$PWD``)::

    python benchmarks/write_chunks.py                       # 48 MB files, 12 rounds
    python benchmarks/write_chunks.py --mb 54 --rounds 6 --dir /tmp/w --json w.json

Each round writes ``--mb`` MB of random bytes into new files in ``--dir`` (kept until the end,
as a build keeps its outputs, so each write needs fresh page-cache memory), once per way:
one ``os.write`` of the whole buffer, ``write_bytes`` (calls of at most ``WRITE_CHUNK``), and
plain loops of 256 KiB, 2 MiB - 4 KiB, 2 MiB and 4 MiB calls. The order of the ways turns by
one each round. It prints each way's CPU milliseconds (the writing thread's, kernel time
included) per round and the median.

Linux sizes a buffered write's page-cache folios by the call's length; a call of 2 MiB or
more can take 2 MiB folios. Whether those cost more depends on the machine: on a virtual
machine whose host has taken back the guest's free 2 MiB blocks, each first touch of one is
slow. The figures are this machine's, not a law.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bearing_data.io.codecs import WRITE_CHUNK, write_bytes

_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_TRUNC


def _loop(size: int) -> Callable[[str, bytes], None]:
    """A writer that hands the kernel ``size`` bytes per call."""

    def write(path: str, data: bytes) -> None:
        view = memoryview(data)
        fd = os.open(path, _FLAGS, 0o666)
        try:
            while view:
                view = view[os.write(fd, view[:size]) :]
        finally:
            os.close(fd)

    return write


def _one_call(path: str, data: bytes) -> None:
    fd = os.open(path, _FLAGS, 0o666)
    try:
        assert os.write(fd, data) == len(data)
    finally:
        os.close(fd)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mb", type=int, default=48, help="size of each file (MB)")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--dir", type=Path, default=None, help="where to write (default: a temp)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    ways: dict[str, Callable[[str, bytes], None]] = {
        "one call": _one_call,
        f"write_bytes ({WRITE_CHUNK >> 10} KiB calls)": write_bytes,
        "256 KiB calls": _loop(256 << 10),
        "2 MiB - 4 KiB calls": _loop((2 << 20) - 4096),
        "2 MiB calls": _loop(2 << 20),
        "4 MiB calls": _loop(4 << 20),
    }
    data = os.urandom(1 << 20) * args.mb
    folder = Path(tempfile.mkdtemp(prefix="write-chunks-", dir=args.dir))
    names = list(ways)
    cpu_ms: dict[str, list[float]] = {n: [] for n in names}
    try:
        for r in range(args.rounds):
            for i in range(len(names)):
                name = names[(i + r) % len(names)]
                path = str(folder / f"r{r}-{i}.bin")
                start = time.thread_time()
                ways[name](path, data)
                cpu_ms[name].append((time.thread_time() - start) * 1e3)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(f"{args.mb} MB per file, {args.rounds} rounds, CPU ms of each write:")
    for name in names:
        runs = " ".join(f"{x:.0f}" for x in cpu_ms[name])
        print(f"  {name:28s} median {statistics.median(cpu_ms[name]):7.1f}  ({runs})")
    if args.json:
        args.json.write_text(json.dumps({"mb": args.mb, "cpu_ms": cpu_ms}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
