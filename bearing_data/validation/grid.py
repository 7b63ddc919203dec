"""``tiles.csv`` and ``blocks.csv`` rows against their city's grid and georeference, and the
city of every row (``ids.city``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.geometry import BlockIndex, TileIndex
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _LONLAT_TOL, _City, _objects, _Rows, _text

__all__: list[str] = []  # helpers of check_dataset, no public names

#: The columns of a row's block index.
_BLOCK_INDEX = ("block_x", "block_y")


def _check_tiles_rows(col: _Collector, tiles: pd.DataFrame, cities: Mapping[str, _City]) -> None:
    """``tiles.grid``: each tiles.csv row against its city's grid and georeference."""
    rows = _Rows(col, layout.TILES_TABLE, tiles, "tile_id")
    city, r, c = rows.text("city_id"), rows.num("row"), rows.num("col")
    for cid, cty in cities.items():
        g, t = cty.grid, cty.grid.tile_size
        idx = np.flatnonzero(city == cid)
        idx = rows.inside("tiles.grid", idx, ("row", "col"), (g.n_tile_rows, g.n_tile_cols), "tile")
        ri, ci = r[idx].astype(np.int64), c[idx].astype(np.int64)
        names = _objects(TileIndex(int(a), int(b)).name(cid) for a, b in zip(ri, ci, strict=True))
        exts = [_ext(p) for p in rows.text("path")[idx]]
        paths = _objects(layout.tile_path(cid, n, e) for n, e in zip(names, exts, strict=True))
        lon, lat = cty.georef.pixel_to_lonlat(ci * t + t / 2, ri * t + t / 2)
        where = "the tile centre through the georeference"
        for name, want, why, tol in (
            ("tile_id", names, "{city}_r{row:02}_c{col:02}", None),
            ("path", paths, "tiles/{city}/{tile_id}.{ext}", None),
            ("x0", ci * t, f"{t} px tiles", 0.0),
            ("y0", ri * t, f"{t} px tiles", 0.0),
            ("x1", ci * t + t, f"{t} px tiles", 0.0),
            ("y1", ri * t + t, f"{t} px tiles", 0.0),
            ("center_lon", lon, where, _LONLAT_TOL),
            ("center_lat", lat, where, _LONLAT_TOL),
        ):
            rows.compare("tiles.grid", name, idx, want, why, tol)


def _check_blocks_rows(col: _Collector, blocks: pd.DataFrame, cities: Mapping[str, _City]) -> None:
    """``tiles.grid`` and ``tiles.block``: each blocks.csv row against its city's grid."""
    rows = _Rows(col, layout.BLOCKS_TABLE, blocks, "block_id")
    city, bxs, bys = rows.text("city_id"), rows.num("block_x"), rows.num("block_y")
    for cid, cty in cities.items():
        g = cty.grid
        idx = np.flatnonzero(city == cid)
        idx = rows.inside("tiles.block", idx, _BLOCK_INDEX, (g.n_blocks_x, g.n_blocks_y), "block")
        blks = [BlockIndex(int(a), int(b)) for a, b in zip(bxs[idx], bys[idx], strict=True)]
        centres = np.array([g.block_center(b) for b in blks], dtype=float).reshape(-1, 2)
        slots = np.array([[t.name(cid) for t in g.block_tiles(b)] for b in blks], dtype=object)
        lon, lat = cty.georef.pixel_to_lonlat(centres[:, 0], centres[:, 1])
        where = "the block centre through the georeference"
        for name, want, why, tol in (
            ("block_id", _objects(b.name(cid) for b in blks), "{city}_b{bx:02}_{by:02}", None),
            ("cx", centres[:, 0], "the corner its tiles share", 0.0),
            ("cy", centres[:, 1], "the corner its tiles share", 0.0),
            ("center_lon", lon, where, _LONLAT_TOL),
            ("center_lat", lat, where, _LONLAT_TOL),
        ):
            rows.compare("tiles.grid", name, idx, want, why, tol)
        for k in range(4):
            want = slots[:, k] if len(blks) else slots
            rows.compare("tiles.block", f"p{k + 1}_tile", idx, want, f"tile p{k + 1} of the block")


def _ext(path: Any) -> str:
    return path.rsplit(".", 1)[-1] if isinstance(path, str) and "." in path else "jpg"


def _check_city_ids(
    col: _Collector, name: str, df: pd.DataFrame, cities: Mapping[str, _City]
) -> None:
    """``ids.city``: rows whose city has no usable cities/{id}/city.json."""
    city = _text(df, "city_id")
    unknown = np.flatnonzero([c is not None and c not in cities for c in city])
    known = ", ".join(sorted(cities)) or "none"
    id_column = next((c for c in ("sample_id", "tile_id", "block_id") if c in df.columns), None)
    _Rows(col, name, df, id_column).flag(
        "ids.city",
        unknown,
        lambda i: f"city_id = {city[i]!r}",
        f"a city with a valid city.json ({known})",
    )
