"""Tiling: a city image into remote-sensing tiles (RSTs), the block (RSB) index, and the city's
record inside the dataset (its image, sidecar, DSM and georeference)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.build.reports import CityReport
from bearing_data.geometry import GridSpec
from bearing_data.io.codecs import encode_image
from bearing_data.io.staging import Stage
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.recipes import GridOptions, OutputOptions, Recipe
from bearing_data.sources.city import CityImage, write_geotiff
from bearing_data.sources.reference import sidecar_from_georeference

__all__ = [
    "grid_for",
    "make_grid",
    "tile_city",
    "tile_step",
    "write_city",
]


def make_grid(city: CityImage, options: GridOptions) -> GridSpec:
    """The tile/block grid of a city under the recipe's grid options."""
    return grid_for(city.width, city.height, options)


def grid_for(width: int, height: int, options: GridOptions) -> GridSpec:
    """The tile/block grid of an image of this size under the recipe's grid options."""
    return GridSpec(width, height, options.tile_size, options.stride_tiles, options.sampling_half)


def write_city(
    stage: Stage,
    city: CityImage,
    grid: GridSpec,
    *,
    source: dict[str, Any],
) -> dict[str, Any]:
    """Stage the city image, its sidecar, its DSM and ``city.json``; return the record."""
    cid = city.city_id
    stage.replace_dir(layout.city_dir(cid))
    write_geotiff(stage.file(layout.city_image(cid)), city.rgb, city.georef, valid=city.valid)
    stage.add_existing(layout.city_image(cid))
    if city.dsm is not None:
        # a reprojected DSM's nodata stays nodata: the file's mask band (sources.warp)
        write_geotiff(stage.file(layout.city_dsm(cid)), city.dsm, city.georef, valid=city.dsm_valid)
        stage.add_existing(layout.city_dsm(cid))
    if city.query is not None:  # the second epoch, on the same grid
        write_geotiff(stage.file(layout.city_query(cid)), city.query.rgb, city.georef,
                      valid=city.query.valid)  # fmt: skip
        stage.add_existing(layout.city_query(cid))
        if city.query.change_mask is not None:
            changed = city.query.change_mask.astype(np.uint8)
            write_geotiff(stage.file(layout.city_query_change(cid)), changed, city.georef)
            stage.add_existing(layout.city_query_change(cid))
        if city.query.dsm is not None:
            write_geotiff(stage.file(layout.city_query_dsm(cid)), city.query.dsm, city.georef)
            stage.add_existing(layout.city_query_dsm(cid))
    sidecar = sidecar_from_georeference(city.georef, "rsi.tif", alt=city.alt, time=city.time)
    stage.write_json(layout.city_sidecar(cid), sidecar)
    lon, lat = city.georef.center_lonlat
    record = {
        "schema_version": "1.0",
        "city_id": cid,
        "source": source,
        "image": layout.city_image(cid),
        "dsm": layout.city_dsm(cid) if city.dsm is not None else None,
        "sidecar": layout.city_sidecar(cid),
        "width": city.width,
        "height": city.height,
        "crop_offset": list(city.crop_offset),
        "georeference": city.georef.to_record(),
        "gsd_m": city.georef.gsd,
        "center_lonlat": [lon, lat],
        "meridian_convergence_deg": city.georef.meridian_convergence(
            city.width / 2, city.height / 2
        ),
        "nodata_fraction": city.nodata_fraction,
        "grid": {
            "tile_size": grid.tile_size,
            "stride_tiles": grid.stride_tiles,
            "sampling_half": grid.half,
            "norm_unit_px": grid.norm_unit,
            "n_tile_rows": grid.n_tile_rows,
            "n_tile_cols": grid.n_tile_cols,
            "n_blocks_x": grid.n_blocks_x,
            "n_blocks_y": grid.n_blocks_y,
        },
    }
    if city.target is not None:
        record["target"] = city.target
    if city.query is not None:
        changes = {} if city.query.change_mask is None else {
            "change_mask": layout.city_query_change(cid)}  # fmt: skip
        if city.query.dsm is not None:
            changes["dsm"] = layout.city_query_dsm(cid)
        record["query"] = {"image": layout.city_query(cid), **city.query.record, **changes}
    stage.write_json(layout.city_record(cid), record)
    return record


def tile_city(
    stage: Stage,
    city: CityImage,
    grid: GridSpec,
    output: OutputOptions,
    progress: Progress = NULL_PROGRESS,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Stage every tile image of a city; return its tiles and blocks tables."""
    cid = city.city_id
    ext = output.image_format
    stage.replace_dir(f"tiles/{cid}")
    tiles = grid.tiles()
    windows = [grid.tile_window(t) for t in tiles]
    rows: list[dict[str, Any]] = []
    # Centre plus four corners of every tile, converted in one vectorised call.
    pts = np.array([[w.center, *w.corners()] for w in windows], dtype=float)  # (N, 5, 2)
    lon, lat = city.georef.pixel_to_lonlat(pts[..., 0], pts[..., 1])
    for i, (tile, win) in enumerate(zip(tiles, windows, strict=True)):
        tid = tile.name(cid)
        rel = layout.tile_path(cid, tid, ext)
        stage.write_bytes(rel, encode_image(city.rgb[win.slices()], ext, output.jpeg_quality))
        x0, y0, x1, y1 = win.bounds
        row = {
            "tile_id": tid,
            "city_id": cid,
            "row": tile.row,
            "col": tile.col,
            "x0": int(x0),
            "y0": int(y0),
            "x1": int(x1),
            "y1": int(y1),
            "path": rel,
            "center_lon": lon[i, 0],
            "center_lat": lat[i, 0],
        }
        for j, corner in enumerate(("tl", "tr", "br", "bl"), start=1):
            row[f"{corner}_lon"] = lon[i, j]
            row[f"{corner}_lat"] = lat[i, j]
        if city.valid is not None:
            row["nodata_fraction"] = float(1.0 - city.valid[win.slices()].mean())
        else:
            row["nodata_fraction"] = 0.0
        rows.append(row)
        progress.advance(1)
    tiles_df = pd.DataFrame(rows)

    blocks = grid.blocks()
    centers = np.array([grid.block_center(b) for b in blocks], dtype=float)
    blon, blat = city.georef.pixel_to_lonlat(centers[:, 0], centers[:, 1])
    brows = []
    for i, b in enumerate(blocks):
        slots = grid.block_tiles(b)
        brow: dict[str, Any] = {
            "block_id": b.name(cid),
            "city_id": cid,
            "block_x": b.block_x,
            "block_y": b.block_y,
            "cx": centers[i, 0],
            "cy": centers[i, 1],
            "center_lon": blon[i],
            "center_lat": blat[i],
        }
        for k, t in enumerate(slots, start=1):
            brow[f"p{k}_tile"] = t.name(cid)
        brows.append(brow)
    return tiles_df, pd.DataFrame(brows)


def tile_step(
    stage: Stage, city: CityImage, source: dict[str, Any], recipe: Recipe, progress: Progress
) -> tuple[CityReport, pd.DataFrame, pd.DataFrame]:
    """Stage a city's record and tiles (``source``: its provenance); its report, tiles and
    blocks tables."""
    grid = make_grid(city, recipe.grid)
    write_city(stage, city, grid, source=source)
    progress.start(f"tiling {city.city_id}", grid.n_tile_rows * grid.n_tile_cols)
    tiles_df, blocks_df = tile_city(stage, city, grid, recipe.output, progress)
    report = CityReport(city.city_id, city.width, city.height, len(tiles_df), len(blocks_df))
    return report, tiles_df, blocks_df
