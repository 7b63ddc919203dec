"""``metadata.csv`` rows: labels, ids and tile paths recomputed per city, vectorised."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.geometry import BlockIndex, heading_to_theta, wrap_degrees
from bearing_data.validation.grid import _BLOCK_INDEX, _check_city_ids
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _HEADING_TOL, _LONLAT_TOL, _TOL, _City, _objects, _Rows

__all__: list[str] = []  # helpers of check_dataset, no public names


def _stem(path: Any) -> str | None:
    """A path's file name without its extension."""
    return path.rsplit("/", 1)[-1].rsplit(".", 1)[0] if isinstance(path, str) else None


def _check_metadata_rows(
    col: _Collector,
    meta: pd.DataFrame,
    cities: Mapping[str, _City],
    tile_paths: Mapping[str, str],
    ext: str,
) -> None:
    """Labels, ids and tile paths of metadata.csv, recomputed per city, vectorised."""
    rows = _Rows(col, layout.METADATA, meta, "sample_id")
    with col.guard("metadata.csv labels", "labels.norm", "labels.vector_norm", "labels.theta"):
        every = np.arange(len(meta))
        c, s = rows.num("x_cosa"), rows.num("y_sina")
        rad = np.deg2rad(rows.num("theta"))
        for check, name, want, why, tol, got in (
            ("labels.norm", "x_uccs", rows.num("x_norm"), "x_norm", _TOL, None),
            ("labels.norm", "y_uccs", -rows.num("y_norm"), "-y_norm", _TOL, None),
            ("labels.vector_norm", "x_cosa^2 + y_sina^2", 1.0 + 0 * c, "1", 1e-6, c * c + s * s),
            ("labels.theta", "x_cosa", np.cos(rad), "cos(theta)", _TOL, None),
            ("labels.theta", "y_sina", np.sin(rad), "sin(theta)", _TOL, None),
        ):
            rows.compare(check, name, every, want, why, tol, got=got)
        theta = heading_to_theta(rows.num("heading_deg"))
        rows.compare(
            "labels.theta", "theta", every, theta, "(360 - heading_deg) % 360", _TOL, angle=True
        )
    city = rows.text("city_id")
    for cid, cty in cities.items():
        checks = ("labels.recomputed", "labels.lonlat", "labels.norm", "tiles.block", "ids.sample")
        with col.guard(f"metadata.csv rows of {cid}", *checks):
            _check_city_rows(rows, cid, cty, np.flatnonzero(city == cid), tile_paths, ext)
    with col.guard("metadata.csv cities", "ids.city"):
        _check_city_ids(col, layout.METADATA, meta, cities)


def _flag_outside(rows: _Rows, idx: NDArray[np.intp], name: str, lim: float) -> None:
    """``labels.norm``: rows whose offset lies outside the block's sampling area."""
    got = rows.num(name)
    out = idx[np.isfinite(got[idx]) & (np.abs(got[idx]) > lim + _TOL)]
    rows.flag(
        "labels.norm",
        out,
        lambda i: f"{name} = {got[i]!r}",
        f"within +-{lim} (the block's sampling area)",
    )


def _check_city_rows(
    rows: _Rows,
    cid: str,
    cty: _City,
    idx: NDArray[np.intp],
    tile_paths: Mapping[str, str],
    ext: str,
) -> None:
    """The checks of one city's metadata rows that need its grid or georeference."""
    g = cty.grid
    bxf, byf = rows.num("block_x"), rows.num("block_y")
    idx = rows.inside("tiles.block", idx, _BLOCK_INDEX, (g.n_blocks_x, g.n_blocks_y), "block")
    bx, by = bxf[idx].astype(np.int64), byf[idx].astype(np.int64)
    t, stride, unit = g.tile_size, g.stride_tiles, g.norm_unit
    u, v = rows.num("u")[idx], rows.num("v")[idx]
    x_norm = (u - t * (bx * stride + 1.0)) / unit
    y_norm = (v - t * (by * stride + 1.0)) / unit
    lon, lat = cty.georef.pixel_to_lonlat(u, v)
    finite = np.isfinite(u) & np.isfinite(v)
    up = np.full(len(idx), np.nan)
    up[finite] = cty.georef.up_azimuth(u[finite], v[finite])
    true_heading = wrap_degrees(rows.num("heading_deg")[idx] + up)
    where = f"pixel (u, v) through the {cid} georeference"
    for check, name, want, why, tol in (
        ("labels.recomputed", "x_norm", x_norm, "(u - cx) / norm_unit_px", _TOL),
        ("labels.recomputed", "y_norm", y_norm, "(v - cy) / norm_unit_px", _TOL),
        ("labels.lonlat", "lon", lon, where, _LONLAT_TOL),
        ("labels.lonlat", "lat", lat, where, _LONLAT_TOL),
    ):
        rows.compare(check, name, idx, want, why, tol)
    rows.compare(
        "labels.recomputed",
        "true_heading_deg",
        idx,
        true_heading,
        "heading_deg + meridian convergence",
        _HEADING_TOL,
        angle=True,
    )
    lim = g.half / unit
    for name in ("x_norm", "y_norm"):
        _flag_outside(rows, idx, name, lim)
    # ids and file names
    si = rows.num("sample_index")[idx]
    has = np.isfinite(si)
    keys = zip(bx[has], by[has], si[has].astype(np.int64), strict=True)
    want_ids = _objects(f"{cid}_b{a:02d}_{b:02d}_s{i:03d}" for a, b, i in keys)
    rows.compare(
        "ids.sample",
        "sample_id",
        idx[has],
        want_ids,
        "{city}_b{block_x:02}_{block_y:02}_s{sample_index:03}",
    )
    ids = rows.text("sample_id")[idx]
    for name in ("json_path", "sat_path"):
        stems = _objects(_stem(p) for p in rows.text(name)[idx])
        rows.compare(
            "ids.sample", f"{name} file name", idx, ids, "named after sample_id", got=stems
        )
    # the block's four tiles, slot by slot (one lookup per block)
    codes, first, inv = np.unique(
        bx * (g.n_blocks_y + 1) + by, return_index=True, return_inverse=True
    )
    for k in range(4):
        names = [g.block_tiles(BlockIndex(int(bx[f]), int(by[f])))[k].name(cid) for f in first]
        paths = _objects(tile_paths.get(n, layout.tile_path(cid, n, ext)) for n in names)
        name = f"p{k + 1}_path"
        rows.compare(
            "tiles.block",
            name,
            idx,
            paths[inv] if len(codes) else paths,
            f"tile p{k + 1} of the block",
        )
