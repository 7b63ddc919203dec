"""``augment``: weather augmentation of the query images (paper protocol or a test variant)."""

from __future__ import annotations

from typing import Annotated

import typer

from bearing_data.cli._common import (
    DatasetArg,
    DryRunOption,
    ForceSizeOption,
    console,
    progress_bar,
)
from bearing_data.cli._parallel import AddressOption, SchedulerOption, WorkersOption, scheduler_from

__all__ = ["augment_cmd"]


def augment_cmd(
    dataset: DatasetArg,
    condition: Annotated[
        str | None,
        typer.Option(
            help="Evaluation variant: every query of --split under rain, snow, fog, "
            "illumination, mixed (one of the four per sample) or normal, written to "
            "weather/CONDITION/metadata.csv. Without it: the paper's training protocol."
        ),
    ] = None,
    split: Annotated[
        str | None,
        typer.Option(
            help="Samples to augment: a value of metadata.csv's split column, or 'all' "
            "(default: train for the protocol, test for a variant)."
        ),
    ] = None,
    view: Annotated[str, typer.Option(help="Query images to augment: sat, uav or query.")] = "sat",
    protocol: Annotated[
        str,
        typer.Option(help="Training recipe: paper (each condition on its own share, disjoint)."),
    ] = "paper",
    fraction: Annotated[
        float, typer.Option(help="Share of the split per condition (paper: 0.2).")
    ] = 0.2,
    seed: Annotated[
        int | None, typer.Option(help="Recipe seed (default: the dataset's root seed).")
    ] = None,
    workers: WorkersOption = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
    force_size: ForceSizeOption = False,
    dry_run: DryRunOption = False,
) -> None:
    """Add weather (rain, snow, fog, illumination) to query images; tiles are never changed.

    The paper protocol gives 20% of the training samples each one of illumination, fog, rain
    and snow: the augmented image is written beside the original as SAMPLE.CONDITION.jpg and
    metadata.csv gains weather, weather_params and weather_path. Each sample's result depends
    only on its id and the seed. A run whose estimate exceeds the free disk or memory is
    refused first (--force-size goes ahead). Needs albumentations
    (pip install 'bearing-data[augment]').
    """
    from bearing_data.augment import augment_dataset
    from bearing_data.estimate import SizeCheck

    sched = scheduler_from(workers, scheduler, scheduler_address)
    with progress_bar() as progress:
        report = augment_dataset(
            dataset,
            protocol=protocol,
            split=split,
            view=view,
            condition=condition,
            seed=seed,
            fraction=fraction,
            workers=sched.n_workers,
            progress=progress,
            scheduler=sched,
            size_check=SizeCheck(force_size, dry_run),
        )
    if dry_run and report.estimate is not None:
        typer.echo(f"dry run: {report.estimate.line()}; nothing written")
        return
    counts = ", ".join(f"{k} {v}" for k, v in report.counts.items())
    console.print(
        f"augmented {report.root}: {report.images} images in {report.seconds:.1f} s "
        f"({counts}); table {report.table}"
    )
