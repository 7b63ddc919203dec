"""``export-reference``: the dataset in the folder layout the reference model code reads."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import DatasetArg, OutOption, console

__all__ = ["export_reference_cmd"]


def export_reference_cmd(
    dataset: DatasetArg,
    out: OutOption,
    paths: Annotated[
        str,
        typer.Option(
            help="'absolute' paths, or 'relative' to --out (run the reference code there)."
        ),
    ] = "absolute",
    view: Annotated[
        str,
        typer.Option(
            help="'sat'; 'uav': also uav_... sets and the merged _v3d set; 'query': the "
            "query-epoch patches (query_path) as the sets' patches and target_path."
        ),
    ] = "sat",
) -> None:
    """Write sat_{res}_{city}_b{N}_s{K} folders with tiles, patches and metadata/metadata.csv."""
    from bearing_data.export import export_reference

    report = export_reference(dataset, out, paths=paths, view=view)
    console.print(
        f"exported {report.samples} samples ({report.files} files) to {Path(report.root)}: "
        + ", ".join(report.sets)
    )
