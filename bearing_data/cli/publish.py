"""``publish``: stage a dataset for the Hugging Face Hub (card + Parquet shards) and upload it."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bearing_data.cli._common import DatasetArg, ForceSizeOption, console, progress_bar
from bearing_data.cli._parallel import AddressOption, SchedulerOption, WorkersOption, scheduler_from
from bearing_data.defaults import DEFAULT_LICENSE, DEFAULT_MAX_SHARD_MB

if TYPE_CHECKING:
    from bearing_data.publishing import PublishOptions, PublishReport

__all__ = ["publish_cmd"]


def _size(n: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"


def publish_cmd(
    dataset: DatasetArg,
    repo_id: Annotated[str, typer.Option("--repo-id", help="Hub dataset repository, OWNER/NAME.")],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="Staging folder, new or empty (default: DATASET-hub beside it)."
        ),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Stage and report what would be uploaded; no upload.")
    ] = False,
    private: Annotated[
        bool, typer.Option("--private", help="Create the Hub repository as private.")
    ] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Publish even if the dataset fails validation.")
    ] = False,
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="parquet (card + Parquet shards) or imagefolder (files + metadata.csv, small "
            "datasets).",
        ),
    ] = "parquet",
    tiles: Annotated[
        str,
        typer.Option(
            help="Parquet tiles: table (a tiles config, referenced by id) or embed (four tile "
            "images in every row, about 5x larger)."
        ),
    ] = "table",
    license: Annotated[
        str,
        typer.Option(
            help="Licence id for the card (default other: no permission implied). The imagery's "
            "licence is yours to check."
        ),
    ] = DEFAULT_LICENSE,
    pretty_name: Annotated[
        str | None, typer.Option(help="Card title (default: the recipe name).")
    ] = None,
    max_shard_mb: Annotated[
        float, typer.Option(help="Largest Parquet shard in MB (the Hub suggests 500 or less).")
    ] = DEFAULT_MAX_SHARD_MB,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume", help="Upload a folder staged before (--out), e.g. after an interruption."
        ),
    ] = False,
    workers: WorkersOption = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
    force_size: ForceSizeOption = False,
) -> None:
    """Publish a dataset to the Hugging Face Hub as a dataset repository.

    Stages README.md (dataset card: licence, configs satellite-view / uav-view / tiles with
    train, validation and test, features, recipe, conventions, counts, leakage) and
    data/{config}/{split}-NNNNN-of-NNNNN.parquet shards, then creates the repository and uploads
    the folder. The token comes from HF_TOKEN or `huggingface-cli login` and is never printed.
    Refuses a dataset that fails validation unless --force. Needs huggingface_hub and pyarrow
    (the publish extra). Shards are written by --workers processes (or on Dask); the staged
    files are the same bytes for any number of workers. A staging folder whose estimate
    exceeds the free disk or memory is refused before it is written (--force-size goes
    ahead); --dry-run prints that estimate, then stages without uploading.
    """
    from bearing_data.estimate import SizeCheck
    from bearing_data.publishing import PublishOptions, publish

    options = PublishOptions(
        repo_id,
        fmt=fmt,
        tiles=tiles,
        license=license,
        pretty_name=pretty_name,
        max_shard_mb=max_shard_mb,
        scheduler=scheduler_from(workers, scheduler, scheduler_address),
    )
    with progress_bar() as progress:
        report = publish(
            dataset,
            options,
            out=out,
            dry_run=dry_run,
            private=private,
            force=force,
            resume=resume,
            progress=progress,
            size_check=SizeCheck(force=force_size),
        )
    _print_report(report, options, dry_run=dry_run)


def _print_report(report: PublishReport, options: PublishOptions, *, dry_run: bool) -> None:
    from bearing_data.publishing import repo_url

    if dry_run and report.estimate is not None:
        console.print(f"estimate: {report.estimate.line()}")
    for note in report.notes:
        console.print(f"note: {note}")
    if report.validation is not None and not report.validation[0]:
        console.print(
            f"warning: the dataset fails validation ({report.validation[1]:,} problem(s)); "
            "publishing anyway (--force)"
        )
    if options.license == DEFAULT_LICENSE:
        console.print(
            "note: the card's licence is 'other' (no permission implied); pass --license once "
            "you know the imagery's licence: redistributing it is your responsibility"
        )
    for part in report.parts:
        n = len(part.files)
        console.print(
            f"  {part.config}/{part.split}: {part.rows:,} rows, {n} file{'s' if n != 1 else ''}"
        )
    if report.parts:
        rate = report.rows / report.seconds if report.seconds > 0 else 0.0
        console.print(f"staged {report.out} in {report.seconds:.1f} s ({rate:,.0f} rows/s)")
    what = f"{report.file_count:,} files, {_size(report.total_bytes)}"
    if dry_run:
        typer.echo(f"dry run: would upload {what} from {report.out} to {repo_url(options.repo_id)}")
    else:
        typer.echo(f"uploaded {what} to {report.url}")
