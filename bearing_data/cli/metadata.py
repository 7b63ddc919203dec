"""``croissant`` and ``stac``: machine-readable metadata of a dataset (the metadata extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import DatasetArg, console, progress_bar

__all__ = ["croissant_cmd", "stac_cmd"]

LicenseOption = Annotated[
    str,
    typer.Option(
        help="Licence id (default other: no permission implied). The imagery's licence is "
        "yours to check."
    ),
]


def croissant_cmd(
    dataset: DatasetArg,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output file (default: DATASET/croissant.json)."),
    ] = None,
    license: LicenseOption = "other",
) -> None:
    """Write the dataset's Croissant metadata (MLCommons), validated with mlcroissant.

    Files with sha256 (tables, manifest, split files, each city's image, DSM and records),
    FileSets of the images, and record sets: splits, cities (CRS, transform, WGS84 box),
    samples, satellite-view / query-view / uav-view (image + every metadata column), tiles.
    Also the licence, the paper's citation, the responsible-AI (rai:) fields and each city's
    spatialCoverage. Needs mlcroissant (pip install 'bearing-data[metadata]').
    """
    from bearing_data.metadata import check_license, write_croissant

    with progress_bar() as progress:
        report = write_croissant(dataset, out, license=check_license(license), progress=progress)
    for note in report.notes:
        console.print(f"note: {note}")
    console.print(
        f"wrote {report.path}: {report.files} files with sha256, {report.file_sets} file sets, "
        f"record sets {', '.join(report.record_sets)}"
    )


def stac_cmd(
    dataset: DatasetArg,
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Catalog folder, new or empty, outside DATASET.")
    ],
    license: LicenseOption = "other",
) -> None:
    """Write a STAC catalog of the dataset (pystac): a Collection, an Item per city.

    Each city Item has its WGS84 footprint, the projection extension (EPSG, transform, shape)
    and assets for the city image and DSM (raster bands), its records, the tiles and metadata
    tables: relative links to the dataset's files, nothing copied. With a split column, a
    label Item per city holds the split regions (GeoJSON). Needs pystac (the metadata extra).
    """
    from bearing_data.metadata import check_license
    from bearing_data.metadata.stac import write_stac

    with progress_bar() as progress:
        report = write_stac(dataset, out, license=check_license(license), progress=progress)
    console.print(
        f"wrote {report.out}/collection.json: {report.items} city item(s), "
        f"{report.label_items} split-region item(s), {report.files} files"
    )
