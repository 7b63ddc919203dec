"""``cities``: a recipe whose cities tile a large source's valid area (one AOI per window)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import console

__all__ = ["cities_cmd"]


def cities_cmd(
    sources: Annotated[
        list[Path], typer.Argument(help="Source rasters: one GeoTIFF or VRT, or mosaic files.")
    ],
    out: Annotated[Path, typer.Option(help="The recipe to write (.yaml).")],
    size_m: Annotated[
        float, typer.Option(help="City side in metres (rounded to whole tiles at --gsd).")
    ] = 1024.0,
    gsd: Annotated[float, typer.Option(help="Metres per pixel of every city.")] = 0.25,
    tile_size: Annotated[int, typer.Option(help="Tile size in pixels (grid.tile_size).")] = 256,
    overlap: Annotated[
        float, typer.Option(help="Share of a city side that neighbouring cities share, in [0, 1).")
    ] = 0.0,
    max_nodata: Annotated[
        float,
        typer.Option(
            help="Largest nodata share of a kept window, in [0, 1]; above 0 it is "
            "written as nodata.max_fraction."
        ),
    ] = 0.0,
    crs: Annotated[
        str,
        typer.Option(
            help="CRS of the city grid: utm (zone of the source centre), source, "
            "or EPSG:nnnn (projected)."
        ),
    ] = "utm",
    name: Annotated[str | None, typer.Option(help="Recipe name (default: from --out).")] = None,
) -> None:
    """Tile the sources' valid area into square cities and write a build recipe listing them.

    The cities lie on a regular lattice in the target CRS, centred on the sources' extent;
    each is an `aoi` (centre in WGS84 and `size_m`) with `gsd` and `crs`, the image path
    relative to the recipe. Windows with more nodata than --max-nodata are skipped (judged from
    the sources' overviews or a decimated mask read, never a full-resolution read).
    """
    from bearing_data.sources.cities import write_cities_recipe

    recipe, plan = write_cities_recipe(
        sources, out, size_m=size_m, gsd=gsd, tile_size=tile_size, crs=crs, overlap=overlap,
        max_nodata=max_nodata, name=name,
    )  # fmt: skip
    side = plan.tiling.side_m
    if abs(side - size_m) > 1e-9:
        console.print(f"note: --size-m {size_m:g} at {gsd:g} m is {plan.side_px} px in whole "
                      f"{tile_size} px tiles: cities are {side:g} m")  # fmt: skip
    console.print(f"wrote {out}: {recipe['description']}")
