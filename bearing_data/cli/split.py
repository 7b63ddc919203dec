"""``split``: train/val/test splits (random, block, region with buffer, city) and their leakage."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from bearing_data.cli._common import DatasetArg, console

__all__ = ["split_cmd"]


def _pct(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:.1f}%"


def split_cmd(
    dataset: DatasetArg,
    strategy: Annotated[
        str, typer.Option(help="random, block, region (cells + buffer) or city (leave one out).")
    ] = "random",
    ratios: Annotated[
        str, typer.Option(help="Shares train,val,test summing to 1 (city: train,val only).")
    ] = "0.7,0.2,0.1",
    seed: Annotated[
        int | None, typer.Option(help="Seed of the split (default: the dataset's root seed).")
    ] = None,
    cell: Annotated[
        int | None, typer.Option(help="Region: cell side in blocks (default 2).")
    ] = None,
    buffer: Annotated[
        int | None,
        typer.Option(
            help="Region: blocks around val/test cells kept out of train (default: the "
            "smallest that rules out overlap, from the grid; 2 at 256 px tiles and patches)."
        ),
    ] = None,
    test_city: Annotated[
        str | None, typer.Option("--test-city", help="City: the city held out for test.")
    ] = None,
    val_city: Annotated[
        str | None,
        typer.Option("--val-city", help="City: a city for val (default: blocks of the others)."),
    ] = None,
    val_test_buffer: Annotated[
        bool | None,
        typer.Option(
            "--val-test-buffer/--no-val-test-buffer",
            help="Region: keep the buffer between val and test too (default: yes, so every "
            "pair is leak-free; --no-val-test-buffer lets val and test touch).",
        ),
    ] = None,
) -> None:
    """Assign every sample to train, val or test (or excluded: a region buffer) and report leakage.

    Writes the split column of metadata.csv, splits/{train,val,test}.csv, splits/leakage.json
    and the manifest's split section; re-running replaces the previous split. Leakage: the share
    of val/test samples whose footprint overlaps a train footprint, or that use a tile of a
    train block.
    """
    from bearing_data.splits import SPLIT_VALUES, split_dataset

    report = split_dataset(
        dataset,
        strategy=strategy,
        ratios=ratios,
        seed=seed,
        cell=cell,
        buffer=buffer,
        test_city=test_city,
        val_city=val_city,
        val_test_buffer=val_test_buffer,
    )
    total = sum(report.counts.values())
    extra = ""
    if report.strategy == "region":
        extra = f", cell {report.cell}, buffer {report.buffer}" + (
            "" if report.val_test_buffer else " (train only)"
        )
    elif report.strategy == "city":
        extra = f", test city {report.test_city}" + (
            f", val city {report.val_city}" if report.val_city else ""
        )
    excluded = report.counts["excluded"]
    kept = total - excluded
    counts = Table(title=f"{report.strategy} split, seed {report.seed}{extra}")
    columns = ["split", "samples", "share", *(["of kept"] if excluded else []), "blocks"]
    for col in columns:
        counts.add_column(col, justify="left" if col == "split" else "right")
    for name in SPLIT_VALUES:
        n = report.counts[name]
        if name == "excluded" and not excluded:
            continue
        of_kept = [_pct(n / kept if name != "excluded" and kept else None)] if excluded else []
        counts.add_row(name, f"{n:,}", _pct(n / total), *of_kept, f"{report.blocks[name]:,}")
    console.print(counts)
    leak = Table(title="leakage")
    for col in ("pair", "samples", "footprint overlap", "shared tile"):
        leak.add_column(col, justify="left" if col == "pair" else "right")
    for key, row in report.leakage.items():
        leak.add_row(
            key.replace("_vs_", " vs "),
            f"{row['samples']:,}",
            _pct(row["footprint_overlap_share"]),
            _pct(row["shared_tile_share"]),
        )
    console.print(leak)
    cost = report.cost
    if cost["excluded"]:
        console.print(
            f"cost: {cost['excluded']:,} of {cost['samples']:,} samples "
            f"({_pct(cost['excluded_share'])}) excluded by the buffers"
        )
    if note := report.buffer_note():
        console.print(f"note: {note}")
    console.print(f"split {report.root} in {report.seconds:.1f} s")
