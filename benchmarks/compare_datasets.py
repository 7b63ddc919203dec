"""Which files of two datasets differ, group by group, from their manifests' sha256.

Usage::

    python benchmarks/compare_datasets.py DATASET_A DATASET_B

A group is a file's top folder and extension (``sat/*.jpg``, ``cities/*.tif``; a file at the
root is its own group). Printed: the file counts, the files only one side lists, per group
how many files differ and how many are the same, and each side's recorded ``software``
versions where they differ. Exit status 0 when every file is the same, 1 otherwise. The
manifests are trusted as they are (``bearing-data validate`` checks a manifest against its
files; run it first on a dataset you did not just build).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any


def _manifest(root: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((root / "manifest.json").read_text())
    return data


def _group(rel: str) -> str:
    top, _, rest = rel.partition("/")
    return f"{top}/*.{rel.rsplit('.', 1)[-1]}" if rest else rel


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    ma, mb = _manifest(args.a), _manifest(args.b)
    fa, fb = ma["files"], mb["files"]
    print(f"files: {len(fa)} in {args.a}, {len(fb)} in {args.b}")
    only = sorted(set(fa) ^ set(fb))
    for rel in only[:20]:
        print(f"  only in {args.a if rel in fa else args.b}: {rel}")
    if len(only) > 20:
        print(f"  ... and {len(only) - 20} more listed on one side only")
    differ: Counter[str] = Counter()
    same: Counter[str] = Counter()
    for rel in sorted(set(fa) & set(fb)):
        (same if fa[rel]["sha256"] == fb[rel]["sha256"] else differ)[_group(rel)] += 1
    print(f"{'group':40s} {'differ':>8s} {'same':>8s}")
    for g in sorted(set(differ) | set(same)):
        print(f"{g:40s} {differ[g]:8d} {same[g]:8d}")
    sa, sb = ma.get("software", {}), mb.get("software", {})
    for name in sorted(set(sa) | set(sb)):
        if sa.get(name) != sb.get(name):
            print(f"software {name}: {sa.get(name, '-')} against {sb.get(name, '-')}")
    identical = not only and not differ
    print("every file the same" if identical else f"{sum(differ.values())} files differ")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
