"""``score`` and ``curate``: per-sample quality columns, and flagging or dropping by them."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.table import Table

from bearing_data.cli._common import DatasetArg, console, progress_bar
from bearing_data.defaults import DUP_DISTANCE_PX, DUP_HEADING_DEG

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["curate_cmd", "score_cmd"]


def _table(title: str, df: pd.DataFrame) -> Table:
    import pandas as pd

    table = Table(title=title, title_justify="left")
    for col in df.columns:
        numeric = pd.api.types.is_numeric_dtype(df[col])
        table.add_column(str(col), justify="right" if numeric else "left")
    for row in df.itertuples(index=False):
        table.add_row(*(f"{v:.2f}" if isinstance(v, float) else str(v) for v in row))
    return table


def score_cmd(
    dataset: DatasetArg,
    dup_distance: Annotated[
        float, typer.Option(help="Near-duplicate centres at most this far apart (px).")
    ] = DUP_DISTANCE_PX,
    dup_heading: Annotated[
        float, typer.Option(help="Near-duplicate headings at most this far apart (degrees).")
    ] = DUP_HEADING_DEG,
    threads: Annotated[int, typer.Option(help="Threads reading patches (0 = up to 4).")] = 0,
) -> None:
    """Add the curation columns to metadata.csv: texture (mean Sobel gradient of the satellite
    patch, grey levels per pixel) and dup_group (near-duplicates of other blocks; -1 = none);
    for cities with a query image, the image-vs-query shift per block (phase correlation, in
    metres) into misregistration.csv, with its median, p95 and max."""
    from bearing_data.curation import score_dataset

    with progress_bar() as progress:
        report = score_dataset(
            dataset, distance=dup_distance, heading=dup_heading, threads=threads, progress=progress
        )
    console.print(_table("texture per city", report.cities))
    if report.misregistration is not None and report.misregistration_cities is not None:
        m = report.misregistration
        console.print(_table("image-vs-query misregistration per city (m)",
                             report.misregistration_cities))  # fmt: skip
        console.print(
            f"misregistration over {m['blocks']} blocks: median {m['median_m']:.3f} m, "
            f"p95 {m['p95_m']:.3f} m, max {m['max_m']:.3f} m (written to {report.root}/"
            "misregistration.csv)"
        )
    console.print(
        f"scored {report.samples} samples of {report.root} in {report.seconds:.1f} s; "
        f"{report.duplicates} samples in {report.groups} near-duplicate groups "
        f"(within {dup_distance:g} px and {dup_heading:g} deg, different blocks)"
    )


def curate_cmd(
    dataset: DatasetArg,
    min_texture: Annotated[
        float | None, typer.Option(help="Flag samples whose texture is below this.")
    ] = None,
    max_nodata: Annotated[
        float | None, typer.Option(help="Flag samples whose nodata fraction is above this.")
    ] = None,
    drop: Annotated[
        bool, typer.Option("--drop", help="Remove flagged samples instead of flagging them.")
    ] = False,
    report: Annotated[
        Path | None, typer.Option(help="Write the per-block counts to this CSV file.")
    ] = None,
    top: Annotated[int, typer.Option(help="Show this many blocks with the most flags.")] = 10,
) -> None:
    """Flag (the 'flag' column) or drop samples below --min-texture or above --max-nodata, and
    report how many per city and per block. Run 'bearing-data score' first for texture."""
    from bearing_data.curation import curate_dataset

    result = curate_dataset(
        dataset,
        min_texture=min_texture,
        max_nodata=max_nodata,
        drop=drop,
        report=report,
        top=top,
    )
    console.print(_table("per city", result.cities))
    if len(result.most_flagged):
        console.print(_table(f"blocks with the most flags (top {top})", result.most_flagged))
    if result.report is not None:
        console.print(f"wrote {result.report}")
    verb = "dropped" if drop else "flagged"
    console.print(
        f"{verb} {result.flagged} of {result.samples} samples in "
        f"{int((result.blocks['flagged'] > 0).sum())} of {len(result.blocks)} blocks "
        f"in {result.seconds:.1f} s"
    )
