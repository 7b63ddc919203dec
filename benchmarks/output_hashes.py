"""Record (or check) the sha256 of every file the toolkit's commands write, for refactors that
must not change a byte of output.

Runs, each as a CLI call in a child process of this interpreter (so ``PYTHONPATH`` picks the
checkout under test):

1. ``build recipes/demo.yaml`` (one synthetic city with UAV views);
2. ``build`` of a small two-city recipe with UAV views, then on it ``split --strategy region``,
   ``augment``, ``score``, ``export-reference``, ``publish --dry-run``, ``baseline``,
   ``evaluate`` and ``benchmark``.

Timing fields of JSON reports (keys named ``*seconds*``, ``*_s``, ``elapsed*``, ``*per_s*``,
``*throughput*``, ``*wall*``) are dropped before hashing; so are the lines of Markdown and
CSV reports that carry them. Everything else is hashed as written.

Usage::

    python benchmarks/output_hashes.py --record before.json  # from the old checkout
    python benchmarks/output_hashes.py --check before.json   # from the new one: exit 1 on a change
    python benchmarks/output_hashes.py --check before.json --diff diff.json --record after.json

``--check`` prints the number of changed files per top-level group (``demo/uav/**``, ...);
``--diff`` writes every missing, new and changed path; with both ``--check`` and ``--record``
one run checks and records the new digests.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path.cwd()  # run from the checkout under test
TWO_CITY = """\
name: two-city-hashes
seed: 7
grid: {tile_size: 256, stride_tiles: 1}
sampling: {per_block: 12, patch_size: 256}
output: {image_format: jpg, jpeg_quality: 95}
cities:
  - id: h1bc
    synthetic: {seed: 3, size: 1024, gsd: 0.25, center: [139.69, 35.67]}
  - id: h2bc
    synthetic: {seed: 4, size: 1024, gsd: 0.3, center: [121.56, 25.03]}
uav:
  tilt_deg: [0, 30]
  per_block: 4
"""
_TIMING = re.compile(r"(seconds|elapsed|wall|per_s|throughput|_s$|^time$|duration|timing)", re.I)
_TIMING_LINE = re.compile(
    r"(seconds|elapsed|wall|samples/s|per second|throughput|\d+(\.\d+)? ?s\b)"
)


def _cli(*args: str, cwd: Path) -> None:
    cmd = [sys.executable, "-c", "from bearing_data.cli import main; main()", *args]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    took = time.perf_counter() - t0
    print(f"  {took:6.1f} s  bearing-data {' '.join(args)}", flush=True)
    if proc.returncode != 0:
        sys.exit(f"command failed ({proc.returncode}): {' '.join(args)}\n{proc.stderr[-2000:]}")


def _strip(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not _TIMING.search(str(k))}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _digest(path: Path, report: bool) -> str:
    data = path.read_bytes()
    if report and path.suffix == ".json":
        data = json.dumps(_strip(json.loads(data)), sort_keys=True).encode()
    elif report and path.suffix in {".md", ".txt"}:
        lines = data.decode().splitlines()
        data = "\n".join(ln for ln in lines if not _TIMING_LINE.search(ln)).encode()
    return hashlib.sha256(data).hexdigest()


def _hash_tree(base: Path, top: str, report: bool = False) -> dict[str, str]:
    root = base / top
    return {
        f"{top}/{p.relative_to(root).as_posix()}": _digest(p, report)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def run(work: Path) -> dict[str, str]:
    """Run every command into ``work``; the digest of every file they wrote."""
    (work / "two.yaml").write_text(TWO_CITY)
    demo = str(ROOT / "recipes" / "demo.yaml")
    _cli("build", demo, "--out", "demo", "--workers", "1", cwd=work)
    _cli("build", "two.yaml", "--out", "two", "--workers", "1", cwd=work)
    # The old train-only buffer: the two-city grid is too small to buffer val from test as well
    _cli("split", "two", "--strategy", "region", "--no-val-test-buffer", cwd=work)
    _cli("augment", "two", "--workers", "1", cwd=work)
    _cli("score", "two", cwd=work)
    _cli("export-reference", "two", "--out", "ref", "--paths", "relative", cwd=work)
    _cli("publish", "two", "--repo-id", "me/two", "--dry-run", "--out", "hub", "--workers", "1",
         cwd=work)  # fmt: skip
    _cli("baseline", "feature-matching", "two", "--split", "test", "--out", "pred.csv", cwd=work)
    _cli("evaluate", "two", "pred.csv", "--split", "test", "--out", "eval", cwd=work)
    _cli("benchmark", "two", "--split", "test", "--out", "bench", "--limit", "20", cwd=work)
    digests: dict[str, str] = {}
    for top in ("demo", "two", "ref", "hub"):
        digests.update(_hash_tree(work, top))
    digests["pred.csv"] = _digest(work / "pred.csv", report=False)
    for top in ("eval", "bench"):
        digests.update(_hash_tree(work, top, report=True))
    return digests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--record", type=Path, help="write the digests to this JSON file")
    parser.add_argument("--check", type=Path, help="compare with digests recorded before")
    parser.add_argument("--diff", type=Path, help="with --check: write every difference here")
    parser.add_argument("--keep", type=Path, help="run in this folder and keep it")
    args = parser.parse_args()
    if args.record is None and args.check is None:
        parser.error("give --record, --check or both")
    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=False)
        digests = run(args.keep)
    else:
        with tempfile.TemporaryDirectory(prefix="bd-hashes-") as tmp:
            digests = run(Path(tmp))
    print(f"{len(digests)} files hashed")
    if args.record:
        args.record.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
    if args.check is None:
        return
    before: dict[str, str] = json.loads(args.check.read_text())
    missing = sorted(set(before) - set(digests))
    extra = sorted(set(digests) - set(before))
    changed = sorted(k for k in set(before) & set(digests) if before[k] != digests[k])
    for name, keys in (("missing", missing), ("new", extra), ("changed", changed)):
        for k in keys[:20]:
            print(f"{name}: {k}")
        if len(keys) > 20:
            print(f"{name}: ... {len(keys) - 20} more")
    groups: dict[str, int] = {}
    for k in changed:
        parts = k.split("/")
        group = "/".join(parts[:2]) + ("/**" if len(parts) > 2 else "")
        groups[group] = groups.get(group, 0) + 1
    for group, count in sorted(groups.items()):
        print(f"changed in {group}: {count}")
    if args.diff:
        lists = {"missing": missing, "new": extra, "changed": changed}
        args.diff.write_text(json.dumps(lists, indent=1) + "\n")
    if missing or extra or changed:
        sys.exit(
            f"outputs differ: {len(missing)} missing, {len(extra)} new, {len(changed)} changed"
        )
    print(f"identical: all {len(digests)} files")


if __name__ == "__main__":
    main()
