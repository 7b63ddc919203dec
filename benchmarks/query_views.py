"""The discriminating benchmark of issue #17 on the Bearing-UAV-90K layout: localisation on a
region split and navigation on a city hold-out, for the satellite view, query epochs at
several gaps and UAV views rendered from a query epoch, every number with its 95 % interval.

Columns (one dataset each, built once and cached under ``--workdir``):

* ``satellite view``: the satellite-view patches of the first gap's build (adding ``query:``
  leaves them byte-identical), ``--view sat``;
* ``query, gap G`` for G in ``--gaps``: the recipe with ``synthetic.query: {gap: G}`` on every
  city, ``--view query``;
* ``UAV from query, gap U``: the recipe with ``synthetic.query: {gap: U}`` (``--uav-gap``,
  default the preset's default gap) and ``uav: {source: query, per_block: N}``
  (``--uav-per-block``), ``--view uav``: the views carry both the epoch gap and the parallax.

Per column: ``split --strategy region --cell C`` (every pair of splits buffered), ``baseline`` +
``evaluate`` on ``--limit`` evenly spaced test samples (intervals: bootstrap over region cells);
then a hard-linked copy of the dataset split ``--strategy city --test-city T`` (default: the
recipe's last city), ``--n-routes`` routes on the test city (``routes --split test``, the same
routes for every column) and ``navigate`` per method on the column's view (intervals: bootstrap
over routes). With ``--model-row``, the ``tiny`` model (``--config``) is trained per column on
that column's queries (``data.view``), through ``bearing_data.model.protocol`` with the single
candidate ``--candidate K=V ...`` (checkpoint chosen on val, test scored once, fingerprints
checked): once on the region split (localisation) and once on the city hold-out (navigation,
the test city unseen in training). Scores are cached per column and method (``--rescore``
redoes the baselines'; a protocol's test is never scored twice). Prints the Markdown table and
writes it to ``--out`` (and the raw numbers beside it as JSON).

Usage (from the repository root)::

    python benchmarks/query_views.py --workdir /tmp/qv6 --limit 1500
    python benchmarks/query_views.py --workdir /tmp/qv6 --limit 1500 --model-row --minutes 30
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
BASELINES = ["m2t-oracle", "m2t-retrieval", "feature-matching"]
MODEL = "bearing-uav (tiny)"
LOC_KEYS = (("recall_at_1", 1), ("lsr_15", 1), ("mle_m", 2), ("mhe_deg", 2))
NAV_KEYS = (("sr", 1), ("spl", 1), ("ne_m", 1))


@dataclass(frozen=True)
class Column:
    """One column of the table: its dataset (built once), the evaluator's view, the model's
    training view."""

    key: str
    title: str
    gap: float
    uav: bool
    view: str
    train_view: str

    @property
    def build(self) -> str:
        return f"uav-gap{self.gap:g}" if self.uav else f"gap{self.gap:g}"


def columns(gaps: list[float], uav_gap: float | None) -> list[Column]:
    cols = [Column("sat", "satellite view", gaps[0], False, "sat", "sat")]
    cols += [Column(f"query-gap{g:g}", f"query, gap {g:g}", g, False, "query", "query")
             for g in gaps]  # fmt: skip
    if uav_gap is not None:
        title = f"UAV from query, gap {uav_gap:g}"
        cols.append(Column(f"uav-gap{uav_gap:g}", title, uav_gap, True, "uav", "uav"))
    return cols


def cli(*args: object) -> None:
    cmd = [sys.executable, "-c", "from bearing_data.cli import main; main()", *map(str, args)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def split_strategy(root: Path) -> str | None:
    manifest = root / "manifest.json"
    if not manifest.is_file():
        return None
    strategy: str | None = json.loads(manifest.read_text()).get("split", {}).get("strategy")
    return strategy


def dataset(args: argparse.Namespace, col: Column) -> Path:
    """The column's dataset (the recipe with every city's query epoch at the column's gap, and
    for the UAV column its views rendered from that epoch), built once, split by region."""
    root = args.workdir / col.build
    if (root / "splits").is_dir() and split_strategy(root) == "region":
        return root
    recipe = yaml.safe_load(args.recipe.read_text())
    for city in recipe["cities"]:
        city["synthetic"]["query"] = {"gap": col.gap}
    if col.uav:
        recipe["uav"] = {**(recipe.get("uav") or {}), "source": "query",
                         "per_block": args.uav_per_block}  # fmt: skip
    path = args.workdir / f"{col.build}.yaml"
    path.write_text(yaml.safe_dump(recipe))
    if not (root / "metadata.csv").is_file():
        cli("build", path, "--out", root)
    cli("split", root, "--strategy", "region", "--cell", args.cell)
    return root


def city_holdout(args: argparse.Namespace, root: Path, test_city: str) -> Path:
    """A hard-linked copy of ``root`` split ``--strategy city --test-city``: every file is shared
    until ``split`` replaces its tables (staged writes land as new files, so ``root`` keeps its
    own)."""
    clone = root.with_name(root.name + "-city")
    if (clone / "splits").is_dir() and split_strategy(clone) == "city":
        return clone
    if clone.exists():
        shutil.rmtree(clone)
    shutil.copytree(root, clone, copy_function=os.link)
    cli("split", clone, "--strategy", "city", "--test-city", test_city)
    return clone


def localisation(root: Path, method: str, view: str, limit: int, out: Path,
                 rescore: bool) -> dict[str, Any]:  # fmt: skip
    """``baseline`` + ``evaluate`` on the region split's test samples."""
    report = out / "evaluation.json"
    if rescore or not report.is_file():
        pred = out.with_suffix(".csv")
        cli("baseline", method, root, "--view", view, "--split", "test", "--limit", limit,
            "--out", pred)  # fmt: skip
        cli("evaluate", root, pred, "--view", view, "--split", "test", "--partial",
            "--out", out)  # fmt: skip
    doc = json.loads(report.read_text())
    return {"overall": doc["overall"], "intervals": doc["intervals"], "failures": doc["failures"],
            "n": doc["n_evaluated"], "notes": doc["notes"]}  # fmt: skip


def navigation(root: Path, method: str, view: str, routes: Path, out: Path,
               rescore: bool) -> dict[str, Any]:  # fmt: skip
    """``navigate`` over the city hold-out's routes."""
    report = out / "navigation.json"
    if rescore or not report.is_file():
        cli("navigate", root, "--localizer", method, "--routes", routes, "--view", view,
            "--out", out)  # fmt: skip
    doc = json.loads(report.read_text())
    return {"overall": doc["overall"], "intervals": doc["intervals"], "notes": doc["notes"]}


def model_protocol(args: argparse.Namespace, root: Path, col: Column, out: Path,
                   nav: bool) -> dict[str, Any]:  # fmt: skip
    """The tiny model on the column's queries: trained on ``root``'s train split, checkpoint
    chosen on val, test scored once (a finished protocol is read back, never rescored)."""
    done = out / "protocol.json"
    if done.is_file() and json.loads(done.read_text())["test"].get("status") == "scored":
        doc: dict[str, Any] = json.loads(done.read_text())
    else:
        import torch

        from bearing_data.model.protocol import Candidate, ProtocolOptions, run_protocol

        torch.set_num_threads(args.threads)
        opts = ProtocolOptions(
            config=args.config,
            overrides=(f"data.view={col.train_view}",),
            candidates=(Candidate("tiny", tuple(args.candidate)),),
            minutes=args.minutes if args.steps is None else None,
            steps=args.steps,
            val_limit=args.val_limit,
            test_limit=args.limit,
            n_routes=args.n_routes if nav else None,
            baselines=(),
            navigation=nav,
            threads=args.threads,
            notes=[f"query_views.py column '{col.title}'"],
        )
        doc = run_protocol(root, out, opts, log=lambda s: print(f"    {s}", flush=True))
    row = doc["test"]["methods"]["bearing-uav"]
    return {
        "loc": {"overall": row["localization"], "intervals": row["localization_intervals"],
                "failures": row["failures"], "n": doc["test"]["n_samples"]},
        "nav": {"overall": row["navigation"], "intervals": row["navigation_intervals"]}
        if row["navigation"] else None,
        "routes": json.loads((out / doc["test"]["benchmark"]).read_text())["routes"],
        "val": doc["candidates"][0]["val"]["metrics"],
        "scored_once": doc["test"]["scored_once"],
        "steps": doc["candidates"][0]["training"]["steps"],
    }  # fmt: skip


def fmt(doc: dict[str, Any] | None, key: str, digits: int) -> str:
    if doc is None:
        return "—"
    overall = doc["overall"]
    value = overall["lsr"]["15"] if key == "lsr_15" else overall.get(key)
    if value is None:
        return "—"
    lo, hi = ((doc.get("intervals") or {}).get("metrics") or {}).get(key, [None, None])
    if lo is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(rows: list[dict[str, Any]], model_command: str | None) -> str:
    """The Markdown table; without a model row, each column says how to measure it."""
    lines = [
        "| query | method | R@1 | LSR@15 | MLE (m) | MHE (°) | failures | n | SR@20 | SPL | "
        "NE (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows):
        loc, nav = r["loc"], r["nav"]
        cells = [fmt(loc, k, d) for k, d in LOC_KEYS]
        failures = "—" if loc["failures"] is None else str(loc["failures"])
        cells += [failures, str(loc["n"]), *(fmt(nav, k, d) for k, d in NAV_KEYS)]
        lines.append(f"| {r['column']} | {r['method']} | " + " | ".join(cells) + " |")
        last = i + 1 == len(rows) or rows[i + 1]["column"] != r["column"]
        if model_command and last:
            lines.append(f"| {r['column']} | {MODEL} | not measured: `{model_command}` |"
                         + " |" * 8)  # fmt: skip
    return "\n".join(lines) + "\n"


def parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workdir", type=Path, default=Path("/tmp/qv6"))
    p.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    p.add_argument("--gaps", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    p.add_argument(
        "--uav-gap",
        type=float,
        default=0.5,
        help="gap of the UAV column's query epoch (the preset's default, 0.5)",
    )
    p.add_argument("--no-uav", action="store_true", help="leave the UAV column out")
    p.add_argument("--uav-per-block", type=int, default=20, help="UAV views per block")
    p.add_argument("--methods", nargs="+", default=BASELINES)
    p.add_argument("--limit", type=int, default=1500, help="evenly spaced test samples")
    p.add_argument("--cell", type=int, default=5, help="region cell side, blocks")
    p.add_argument("--test-city", default=None, help="city hold-out (default: the last city)")
    p.add_argument("--n-routes", type=int, default=20, help="routes on the test city")
    p.add_argument("--no-navigation", action="store_true", help="localisation only")
    p.add_argument("--rescore", action="store_true", help="score the baselines again")
    p.add_argument("--model-row", action="store_true", help="train and score the tiny model")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, help="model budget (default 30)")
    budget.add_argument("--steps", type=int, default=None, help="model budget in steps")
    p.add_argument("--candidate", nargs="*", default=[], metavar="K=V",
                   help="the model's single option set (SECTION.KEY=VALUE)")  # fmt: skip
    p.add_argument("--config", type=Path, default=REPO / "recipes" / "model-tiny.yaml")
    p.add_argument("--val-limit", type=int, default=None, help="val samples the choice uses")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument(
        "--out", type=Path, default=None, help="Markdown table (default WORKDIR/table.md)"
    )
    args = p.parse_args(argv)
    if args.model_row and args.steps is None and args.minutes is None:
        args.minutes = 30.0
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    args.workdir.mkdir(parents=True, exist_ok=True)
    recipe = yaml.safe_load(args.recipe.read_text())
    test_city = args.test_city or str(recipe["cities"][-1]["id"])
    nav_on = not args.no_navigation
    rows: list[dict[str, Any]] = []
    routes: Path | None = None
    t_all = time.perf_counter()
    for col in columns(args.gaps, None if args.no_uav else args.uav_gap):
        t0 = time.perf_counter()
        root = dataset(args, col)
        city = city_holdout(args, root, test_city) if nav_on else None
        print(f"{col.title}: datasets ready in {time.perf_counter() - t0:.0f} s", flush=True)
        if city is not None and routes is None:
            routes = args.workdir / f"routes-{test_city}.geojson"
            if not routes.is_file():
                cli("routes", city, "--split", "test", "--n", args.n_routes, "--out", routes)
        scores = args.workdir / "scores" / col.key
        scores.mkdir(parents=True, exist_ok=True)
        for method in args.methods:
            t0 = time.perf_counter()
            loc = localisation(root, method, col.view, args.limit, scores / method, args.rescore)
            nav = None
            if city is not None and routes is not None:
                nav = navigation(city, method, col.view, routes, scores / f"{method}_nav",
                                 args.rescore)  # fmt: skip
            rows.append({"column": col.title, "method": method, "loc": loc, "nav": nav})
            print(f"  {method:16s} MLE {fmt(loc, 'mle_m', 2)}  SR@20 {fmt(nav, 'sr', 1)} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
        if args.model_row:
            t0 = time.perf_counter()
            region = model_protocol(args, root, col, args.workdir / "model" / col.key, False)
            row = {"column": col.title, "method": MODEL, "loc": region["loc"], "nav": None,
                   "model": {"region": region}}  # fmt: skip
            if city is not None:
                held = model_protocol(args, city, col, args.workdir / "model" / f"{col.key}-city",
                                      True)  # fmt: skip
                ours = json.loads(routes.read_text()) if routes else None
                ids = [f["properties"]["route_id"] for f in (ours or {}).get("features", [])]
                if ids and held["routes"] != ids:
                    print("  warning: the model flew other routes than the baselines", flush=True)
                row["nav"], row["model"]["city"] = held["nav"], held
            rows.append(row)
            print(
                f"  {MODEL:16s} MLE {fmt(row['loc'], 'mle_m', 2)}  SR@20 "
                f"{fmt(row['nav'], 'sr', 1)} ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
    command = None if args.model_row else "query_views.py --model-row --minutes 30"
    text = table(rows, command)
    out = args.out or args.workdir / "table.md"
    out.write_text(text)
    out.with_suffix(".json").write_text(json.dumps(
        {"args": {k: str(v) for k, v in vars(args).items()}, "test_city": test_city,
         "routes": str(routes), "rows": rows}, indent=1))  # fmt: skip
    print("\n" + text)
    print(f"total {time.perf_counter() - t_all:.0f} s; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
