"""``build``, ``tile`` and ``sample``: the dataset builder's commands."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bearing_data import layout
from bearing_data.cli._common import (
    DatasetArg,
    DryRunOption,
    ForceSizeOption,
    OutOption,
    console,
    progress_bar,
)
from bearing_data.cli._parallel import AddressOption, SchedulerOption, WorkersOption, scheduler_from
from bearing_data.errors import ParameterError
from bearing_data.parallel import early_start

if TYPE_CHECKING:
    from bearing_data.build import BuildReport

__all__ = ["build_cmd", "sample_cmd", "tile_cmd"]

#: What the workers of build and sample run (they import it while this process imports it).
PIPELINE = "bearing_data.build.pipeline"

GsdOption = Annotated[
    float | None,
    typer.Option(help="Metres per pixel of the city grid, overriding the recipe (pyramid levels)."),
]
OverwriteOption = Annotated[
    bool, typer.Option(help="Replace an existing bearing-data dataset in --out.")
]


def _summary(report: BuildReport, verb: str) -> None:
    if report.estimate is not None and not report.cities:  # a dry run
        typer.echo(f"dry run: {report.estimate.line()}; nothing written")
        return
    if report.resumed_commit:
        console.print("resumed: the interrupted run had finished; its files are now in place")
    elif report.resumed_units:
        console.print(f"resumed: {report.resumed_units} finished work units reused")
    for c in report.cities:
        extra = f", {c.redraws} redrawn, {c.dropped} dropped" if (c.redraws or c.dropped) else ""
        console.print(
            f"  {c.city_id}: {c.width}x{c.height} px, {c.tiles} tiles, {c.blocks} blocks, "
            f"{c.samples} samples{extra}"
        )
    console.print(
        f"{verb} {report.root}: {report.tiles} tiles, {report.blocks} blocks, "
        f"{report.samples} samples in {report.seconds:.1f} s"
    )


def _city_overrides(values: list[str]) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for v in values:
        cid, sep, path = v.partition("=")
        if not sep or not cid or not path:
            raise ParameterError(
                f"--city '{v}' is not ID=PATH", "write it like --city 34bc=tokyo.jpg"
            )
        out[cid] = Path(path)
    return out


def build_cmd(
    recipe: Annotated[Path, typer.Argument(help="YAML build recipe, e.g. recipes/demo.yaml.")],
    out: OutOption,
    city: Annotated[
        list[str],
        typer.Option(help="Use a real image for a recipe city: ID=PATH (repeatable)."),
    ] = [],  # noqa: B006 - typer reads the default, it is never mutated
    gsd: GsdOption = None,
    overwrite: OverwriteOption = False,
    workers: WorkersOption = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
    force_size: ForceSizeOption = False,
    dry_run: DryRunOption = False,
) -> None:
    """Build a dataset from a recipe: synthesise or ingest each city, tile it, sample poses.

    Writes tiles, satellite-view patches with per-sample JSON, metadata.csv, tiles.csv,
    blocks.csv and manifest.json (with every file's sha256). Blocks run on --workers
    processes (or Dask); an interrupted build (Ctrl-C, kill, power loss) resumes where it
    stopped when the same command is run again. A build whose estimate exceeds the free
    disk or memory is refused before it writes anything (--force-size goes ahead).
    """
    sched = scheduler_from(workers, scheduler, scheduler_address)
    with early_start(sched, PIPELINE):  # the workers start while the library loads
        from bearing_data.build import build_recipe_file
        from bearing_data.estimate import SizeCheck

        with progress_bar() as progress:
            report = build_recipe_file(
                recipe,
                out,
                city_images=_city_overrides(city),
                gsd=gsd,
                overwrite=overwrite,
                progress=progress,
                scheduler=sched,
                size_check=SizeCheck(force_size, dry_run),
            )
    _summary(report, "built")


def tile_cmd(
    city: Annotated[Path, typer.Argument(help="City image: GeoTIFF, or JPEG/PNG + sidecar JSON.")],
    out: OutOption,
    city_id: Annotated[
        str, typer.Option("--city-id", help="City id, 2-4 letters/digits (e.g. 34bc).")
    ] = "01bc",
    tile_size: Annotated[int, typer.Option(help="Tile (RST) size in pixels.")] = 256,
    stride_tiles: Annotated[int, typer.Option(help="Block stride in tiles.")] = 1,
    fit: Annotated[
        str, typer.Option(help="Size not a multiple of the tile size: 'error' or 'crop'.")
    ] = "error",
    black_border: Annotated[
        bool, typer.Option(help="Treat black regions touching the border as nodata.")
    ] = False,
    dsm: Annotated[Path | None, typer.Option(help="DSM GeoTIFF on the same grid.")] = None,
    image_format: Annotated[str, typer.Option("--format", help="jpg or png.")] = "jpg",
    gsd: GsdOption = None,
) -> None:
    """Cut a city image into tiles and index its 2x2 blocks inside a dataset folder.

    Adds the city to the dataset if other cities are there already.
    """
    from bearing_data.build import tile_image

    with progress_bar() as progress:
        report = tile_image(
            city,
            out,
            city_id=city_id,
            tile_size=tile_size,
            stride_tiles=stride_tiles,
            fit=fit,
            black_border=black_border,
            dsm=dsm,
            image_format=image_format,
            gsd=gsd,
            progress=progress,
        )
    _summary(report, "tiled")


def sample_cmd(
    dataset: DatasetArg,
    per_block: Annotated[
        int | None, typer.Option(help="Poses per block (default: the dataset's recipe, 100).")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Root seed (default: the recipe's).")] = None,
    patch_size: Annotated[int | None, typer.Option(help="Patch size in pixels.")] = None,
    city: Annotated[list[str], typer.Option(help="Only these city ids (repeatable).")] = [],  # noqa: B006 - typer reads the default, it is never mutated
    poses: Annotated[
        Path | None,
        typer.Option(
            help="CSV/JSON of poses (lon, lat, heading from true north; optional tilt, "
            "altitude, image, sample_id): one sample at each, none drawn."
        ),
    ] = None,
    workers: WorkersOption = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
    force_size: ForceSizeOption = False,
    dry_run: DryRunOption = False,
) -> None:
    """Draw poses in every block and write satellite-view patches, JSON and metadata.csv.

    Each block's poses come from its own seed, so re-running any subset gives the same samples.
    With --poses (e.g. from poses-from-images) every pose gets one sample exactly there, in the
    block whose sampling area holds it; poses outside every block or over nodata are listed
    in poses/report.csv with the reason.

    A run whose estimate exceeds the free disk or memory is refused first (--force-size).
    """
    sched = scheduler_from(workers, scheduler, scheduler_address)
    with early_start(sched, PIPELINE):
        from bearing_data.build import sample_dataset
        from bearing_data.estimate import SizeCheck

        with progress_bar() as progress:
            report = sample_dataset(
                dataset,
                per_block=per_block,
                seed=seed,
                patch_size=patch_size,
                cities=city or None,
                poses=poses,
                progress=progress,
                scheduler=sched,
                size_check=SizeCheck(force_size, dry_run),
            )
    _summary(report, "sampled")
    if report.poses is not None:
        missed = {k: n for k, n in report.poses.items() if k != "sampled" and n}
        why = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in missed.items())
        console.print(
            f"poses: {report.poses['sampled']} sampled, {sum(missed.values())} not sampled"
            + (f" ({why})" if why else "")
            + f"; every pose with its reason in {report.root / layout.POSE_REPORT}"
        )
    if report.invalidated:
        console.print(
            f"note: new samples made {', '.join(report.invalidated)} stale; they were removed "
            "(run split / augment / score again)"
        )
