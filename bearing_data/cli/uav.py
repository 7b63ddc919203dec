"""``render``, ``attach-uav``, ``export-poses`` and ``preview-uav``: the UAV view commands.

Thin layers over :mod:`bearing_data.uav` and :mod:`bearing_data.preview`; libraries are
imported inside each command so that ``bearing-data --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, cast

import typer

from bearing_data.cli._common import (
    DatasetArg,
    DryRunOption,
    ForceSizeOption,
    console,
    progress_bar,
)
from bearing_data.cli._parallel import AddressOption, SchedulerOption, WorkersOption, scheduler_from
from bearing_data.errors import ParameterError

__all__ = ["attach_uav_cmd", "export_poses_cmd", "preview_uav_cmd", "render_cmd"]


def _range(text: str, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(p) for p in text.split(","))
    except ValueError:
        raise ParameterError(
            f"{name} '{text}' is not MIN,MAX", f"write it like {name} 0,30"
        ) from None
    return lo, hi


def _dsm_args(items: list[str], cities: list[str]) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for item in items:
        if "=" in item:
            cid, _, path = item.partition("=")
            out[cid] = Path(path)
        elif len(cities) == 1:
            out[cities[0]] = Path(item)
        else:
            raise ParameterError(
                f"--dsm '{item}' does not name its city", "write --dsm ID=PATH (or pass one --city)"
            )
    return out


def render_cmd(
    dataset: DatasetArg,
    view: Annotated[str, typer.Option(help="View to render (only 'uav').")] = "uav",
    city: Annotated[
        list[str], typer.Option("--city", help="City id to render (repeatable; default: all).")
    ] = [],  # noqa: B006 - typer reads the default, it is never mutated
    dsm: Annotated[
        list[str],
        typer.Option(
            "--dsm",
            help="DSM GeoTIFF on the city grid, heights in metres, as ID=PATH (or PATH with one "
            "--city); copied into the dataset. Without one a city renders over its own DSM, "
            "else flat ground.",
        ),
    ] = [],  # noqa: B006
    tilt: Annotated[
        str | None, typer.Option(help="Tilt range from nadir MIN,MAX in degrees (recipe: 0,30).")
    ] = None,
    height: Annotated[
        float | None, typer.Option(help="Camera height above ground, m (default 204.5 per 64 m).")
    ] = None,
    seed_offset: Annotated[
        int | None, typer.Option(help="Redraw tilts and photometry without moving the poses.")
    ] = None,
    photometric: Annotated[
        bool, typer.Option(help="Exposure/white-balance/gamma shift, haze and extra shadows.")
    ] = True,
    source: Annotated[
        str | None,
        typer.Option(help="Epoch to ray-cast over: reference or query (recipe: uav.source)."),
    ] = None,
    workers: WorkersOption = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
    force_size: ForceSizeOption = False,
    dry_run: DryRunOption = False,
) -> None:
    """Render a UAV view (UVP) for every sample: a tilted pinhole camera ray-cast into the DSM.

    Writes uav/{city}/{block}/{sample}.jpg, adds a 'uav' object (camera model, footprint,
    photometry) to each sample JSON and a uav_path column to metadata.csv. Settings come from
    the recipe's uav section; the options override them and are recorded in the manifest.
    """
    from bearing_data.estimate import SizeCheck
    from bearing_data.uav.dataset import render_dataset
    from bearing_data.uav.spec import SpecOverrides

    sched = scheduler_from(workers, scheduler, scheduler_address)
    overrides = SpecOverrides(
        tilt_deg=None if tilt is None else _range(tilt, "--tilt"),
        height_m=height,
        seed_offset=seed_offset,
        photometric=photometric,
        source=source,
    )
    with progress_bar() as progress:
        report = render_dataset(
            dataset,
            cities=city or None,
            dsm=_dsm_args(dsm, city),
            overrides=overrides,
            view=view,
            progress=progress,
            scheduler=sched,
            size_check=SizeCheck(force_size, dry_run),
        )
    if dry_run and report.estimate is not None:
        typer.echo(f"dry run: {report.estimate.line()}; nothing written")
        return
    kinds = ", ".join(
        f"{cid}: {n} ({'DSM' if report.with_dsm[cid] else 'flat ground'})"
        for cid, n in report.views.items()
    )
    console.print(
        f"rendered {report.total} UAV views in {report.seconds:.1f} s "
        f"({report.views_per_second:.0f} views/s rendering) - {kinds}"
    )


def attach_uav_cmd(
    dataset: DatasetArg,
    src: Annotated[
        Path, typer.Option("--from", help="Folder of UAV images (searched recursively).")
    ],
    poses: Annotated[
        Path | None,
        typer.Option(
            help="CSV/JSON of poses (file, lon, lat, heading from true north, optional tilt, "
            "altitude or target_lon/target_lat); without it files are named {sample_id}.jpg."
        ),
    ] = None,
    tolerance_m: Annotated[float, typer.Option(help="Largest pose-to-sample distance, m.")] = 5.0,
    tolerance_deg: Annotated[float, typer.Option(help="Largest heading difference, deg.")] = 10.0,
    fit: Annotated[
        str | None,
        typer.Option(help="Images not patch-size square: crop, resize or error (recipe: crop)."),
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="Also write the report (unmatched, rejected) as JSON.")
    ] = None,
) -> None:
    """Attach captured or externally rendered UAV images to samples (by id or by pose)."""
    from bearing_data.uav.attach import attach_uav

    result = attach_uav(
        dataset,
        src,
        poses=poses,
        tolerance_m=tolerance_m,
        tolerance_deg=tolerance_deg,
        fit=cast(Literal["crop", "resize", "error"] | None, fit),
        report_path=report,
    )
    console.print(
        f"attached {len(result.attached)} UAV images; {len(result.unmatched)} files matched no "
        f"sample, {len(result.rejected)} were rejected; {result.without_uav} samples of those "
        "cities have no UAV view"
    )
    for name in result.unmatched[:10]:
        console.print(f"  unmatched: {name}")
    for name, why in list(result.rejected.items())[:10]:
        console.print(f"  rejected: {name}: {why}")
    if report is not None:
        console.print(f"wrote {report}")


def export_poses_cmd(
    dataset: DatasetArg,
    fmt: Annotated[str, typer.Option("--format", help="kml (Google Earth), csv or json.")] = "kml",
    out: Annotated[Path | None, typer.Option("--out", "-o", help="File to write.")] = None,
    altitude_mode: Annotated[
        str,
        typer.Option(help="relativeToGround (height above ground) or absolute (+ DSM ground)."),
    ] = "relativeToGround",
    city: Annotated[list[str], typer.Option("--city", help="Only this city (repeatable).")] = [],  # noqa: B006
    split: Annotated[str | None, typer.Option(help="Only this split (train, val, test).")] = None,
) -> None:
    """Export every sample's UAV camera (position, altitude, heading, tilt, roll) for Google
    Earth (KML 2.2 <Camera> per sample) or other renderers (CSV/JSON, same fields)."""
    from bearing_data.uav.poses import export_poses

    path = out or Path(f"poses.{fmt}")
    result = export_poses(
        dataset,
        path,
        cast(Literal["kml", "csv", "json"], fmt),
        altitude_mode=cast(Literal["relativeToGround", "absolute"], altitude_mode),
        cities=city or None,
        split=split,
    )
    console.print(f"wrote {result.poses} poses to {result.path}")


def preview_uav_cmd(
    dataset: DatasetArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG to write.")] = Path("uav.png"),
    n: Annotated[int, typer.Option("--n", help="How many samples (rows).")] = 4,
    sample: Annotated[
        list[str], typer.Option("--sample", help="Sample id to show (repeatable).")
    ] = [],  # noqa: B006
) -> None:
    """Contact sheet: map with both footprints, satellite-view patch and UVP per sample (the
    most leaning view first, so a tall building is in it)."""
    from bearing_data.preview import write_uav_sheet

    console.print(f"wrote {write_uav_sheet(dataset, out, n, sample or None)}")
