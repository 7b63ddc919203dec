"""Localisation on the Bearing-UAV-90K layout, satellite view against query epochs (issue #17).

For each gap of ``--gaps``: build the 90k recipe with ``synthetic.query: {gap: G}`` on every
city (cached under ``--workdir``), ``split --strategy region --cell 5`` (val and test buffered
from each other and from train), then ``baseline`` + ``evaluate`` on ``--limit`` evenly
spaced test samples for every method of ``--methods``, on the satellite view (from the first
build: adding ``query:`` leaves it byte-identical) and on the query view. Prints a Markdown
table: R@1, LSR@15, MLE and MHE with their 95 % intervals (bootstrap over region cells, as
``evaluate`` reports them), and the failures.

Usage (from the repository root)::

    python benchmarks/query_views.py --workdir /tmp/qv --limit 1500
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]


def cli(*args: object) -> None:
    cmd = [sys.executable, "-c", "from bearing_data.cli import main; main()", *map(str, args)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def dataset(workdir: Path, gap: float) -> Path:
    """The 90k layout with every city's query epoch at ``gap``, built and split once."""
    root = workdir / f"gap{gap:g}"
    if (root / "splits").is_dir():
        return root
    recipe = yaml.safe_load((REPO / "recipes" / "bearing-uav-90k.yaml").read_text())
    for city in recipe["cities"]:
        city["synthetic"]["query"] = {"gap": gap}
    path = workdir / f"gap{gap:g}.yaml"
    path.write_text(yaml.safe_dump(recipe))
    cli("build", path, "--out", root)
    cli("split", root, "--strategy", "region", "--cell", 5)
    return root


def score(root: Path, method: str, view: str, limit: int, out: Path) -> dict[str, Any]:
    pred = out / f"{method}_{view}.csv"
    cli("baseline", method, root, "--view", view, "--split", "test", "--limit", limit,
        "--out", pred)  # fmt: skip
    cli(
        "evaluate",
        root,
        pred,
        "--view",
        view,
        "--split",
        "test",
        "--partial",
        "--out",
        out / f"{method}_{view}",
    )
    doc: dict[str, Any] = json.loads((out / f"{method}_{view}" / "evaluation.json").read_text())
    return doc


def cell(doc: dict[str, Any], key: str, digits: int = 2) -> str:
    value = doc["overall"][key] if key != "lsr_15" else doc["overall"]["lsr"]["15"]
    lo, hi = doc["intervals"]["metrics"].get(key, [None, None])
    if lo is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workdir", type=Path, default=Path("/tmp/qv"))
    p.add_argument("--gaps", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    p.add_argument("--methods", nargs="+", default=["m2t-oracle", "m2t-retrieval",
                                                     "feature-matching"])  # fmt: skip
    p.add_argument("--limit", type=int, default=1500)
    args = p.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, gap in enumerate(args.gaps):
        t0 = time.perf_counter()
        root = dataset(args.workdir, gap)
        print(f"gap {gap:g}: dataset ready in {time.perf_counter() - t0:.0f} s", flush=True)
        views = (["sat"] if i == 0 else []) + ["query"]
        for view in views:
            for method in args.methods:
                t0 = time.perf_counter()
                out = args.workdir / "scores" / f"gap{gap:g}"
                out.mkdir(parents=True, exist_ok=True)
                doc = score(root, method, view, args.limit, out)
                column = "satellite view" if view == "sat" else f"query, gap {gap:g}"
                rows.append((column, method, doc, time.perf_counter() - t0))
                print(f"  {column:16s} {method:16s} MLE {cell(doc, 'mle_m')} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    print("\n| query | method | R@1 | LSR@15 | MLE (m) | MHE (deg) | failures | n |")
    print("|---|---|---|---|---|---|---|---|")
    for column, method, doc, _ in rows:
        mhe = cell(doc, "mhe_deg") if doc["overall"].get("mhe_deg") is not None else "—"
        r1, lsr = cell(doc, "recall_at_1", 1), cell(doc, "lsr_15", 1)
        n, failed = doc["n_evaluated"], doc["failures"]
        mle = cell(doc, "mle_m")
        failed = "—" if failed is None else failed
        print(f"| {column} | {method} | {r1} | {lsr} | {mle} | {mhe} | {failed} | {n} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
