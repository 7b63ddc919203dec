"""``poses-from-images``: the poses table of a folder of drone photos (EXIF GPS, DJI XMP)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import console, progress_bar

__all__ = ["poses_from_images_cmd"]


def poses_from_images_cmd(
    src: Annotated[
        Path, typer.Argument(help="Folder of drone photos (JPEG, searched recursively).")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Poses table to write (CSV).")] = Path(
        "poses.csv"
    ),
    declination: Annotated[
        float,
        typer.Option(
            help="Magnetic declination in degrees, east positive, for photos whose headings are "
            "magnetic: true heading = magnetic heading + declination (default 0: true north)."
        ),
    ] = 0.0,
) -> None:
    """Read each photo's GPS position, heading, gimbal tilt, altitude and intrinsics (EXIF and
    DJI XMP) into a poses table for 'sample --poses' and 'attach-uav --poses'.

    Photos without a GPS position or a heading are listed, skipped and counted.
    """
    from bearing_data.uav.photos import poses_from_images

    with progress_bar() as progress:
        report = poses_from_images(src, out, declination=declination, progress=progress)
    for name, why in list(report.skipped.items())[:20]:
        console.print(f"  skipped: {name}: {why}")
    more = len(report.skipped) - 20
    if more > 0:
        console.print(f"  ... and {more} more skipped")
    console.print(
        f"wrote {report.poses} poses to {report.out}; {len(report.skipped)} photos skipped"
    )
