"""Poses given by the user (``sample --poses``): the poses file read and checked, and the ground
point each pose's view centre sees.

A poses file is a CSV, or JSON (a list of objects or ``{"poses": [...]}``), one pose per row:
``lon, lat`` (WGS84 degrees, the camera position) and ``heading`` (degrees clockwise from *true*
north), optionally ``tilt`` (degrees from nadir), ``altitude`` (camera height above the ground,
metres), ``image`` (the photo of the pose), ``sample_id`` (the user's id of the pose) and
``target_lon, target_lat`` (the ground point the optical axis meets). ``poses-from-images``
writes such a table (schemas/poses.schema.json); so does ``export-poses --format csv``.

The sample of a pose is centred on that ground point: the pose itself for a nadir view (tilt 0,
no target), else the given target, else the point ``altitude * tan(tilt)`` ahead along the
heading on the WGS84 ellipsoid (flat ground), because a sample's labels are the point its
view's centre pixel sees (the UVP convention of ``render`` and ``attach-uav``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from pyproj import Geod

from bearing_data.errors import ParameterError
from bearing_data.io.codecs import hash_file

__all__ = ["POSE_ALIASES", "PoseFile", "ground_points", "read_pose_file"]

_GEOD = Geod(ellps="WGS84")

#: Other spellings of the canonical columns (the export-poses and attach-uav tables among them).
POSE_ALIASES = {
    "longitude": "lon",
    "lng": "lon",
    "latitude": "lat",
    "heading_deg": "heading",
    "true_heading_deg": "heading",
    "tilt_deg": "tilt",
    "altitude_m": "altitude",
    "file": "image",
    "path": "image",
    "pose_id": "sample_id",
}
_REQUIRED = ("lon", "lat", "heading")
_NUMERIC = ("lon", "lat", "heading", "tilt", "altitude", "target_lon", "target_lat")
_RANGES: dict[str, tuple[float, float, str]] = {
    "lon": (-180.0, 180.0, "[-180, 180] degrees"),
    "lat": (-90.0, 90.0, "[-90, 90] degrees"),
    "target_lon": (-180.0, 180.0, "[-180, 180] degrees"),
    "target_lat": (-90.0, 90.0, "[-90, 90] degrees"),
}
_FIX = (
    "give lon, lat (WGS84 degrees) and heading (degrees from true north) per pose, optionally "
    "tilt, altitude, image, sample_id"
)


@dataclass(frozen=True)
class PoseFile:
    """A checked poses file: its rows with canonical columns, and where it came from."""

    path: Path
    table: pd.DataFrame
    sha256: str

    @property
    def source(self) -> str:
        """How samples name their pose source, e.g. ``file:flight.csv``."""
        return f"file:{self.path.name}"


def _load(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise ParameterError(f"poses file '{path}' does not exist", "check the --poses path")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
            rows = data.get("poses", data) if isinstance(data, dict) else data
            if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
                raise ValueError("not a list of pose objects")
            return pd.DataFrame(rows)
        return pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""])
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.ParserError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise ParameterError(
            f"cannot read poses file '{path}' ({why})",
            "give a CSV with a header row, or JSON: a list of pose objects",
        ) from exc


def _numbers(path: Path, table: pd.DataFrame, col: str) -> NDArray[np.float64]:
    """A column as floats; one line naming the first row whose value is not a number."""
    raw = table[col]
    vals = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    given = raw.notna().to_numpy() & (raw.astype(str).str.strip() != "").to_numpy()
    bad = np.flatnonzero(given & ~np.isfinite(vals))
    if len(bad):
        i = int(bad[0])
        raise ParameterError(
            f"poses file '{path}' row {i + 1}: {col} {raw.iloc[i]!r} is not a number", _FIX
        )
    if col in _REQUIRED:
        missing = np.flatnonzero(~given)
        if len(missing):
            raise ParameterError(
                f"poses file '{path}' row {int(missing[0]) + 1}: {col} is missing", _FIX
            )
    return np.where(given, vals, np.nan)


def _check_range(
    path: Path, col: str, vals: NDArray[np.float64], ok: NDArray[Any], want: str
) -> None:
    bad = np.flatnonzero(np.isfinite(vals) & ~ok)
    if len(bad):
        i = int(bad[0])
        raise ParameterError(
            f"poses file '{path}' row {i + 1}: {col} {vals[i]:g} is outside {want}", _FIX
        )


def _unique(path: Path, table: pd.DataFrame, col: str) -> None:
    if col not in table.columns:
        return
    vals = table[col]
    dup = vals.notna() & vals.duplicated(keep=False)
    if dup.any():
        rows = np.flatnonzero(dup.to_numpy())[:2] + 1
        raise ParameterError(
            f"poses file '{path}': {col} {vals.iloc[rows[0] - 1]!r} appears in rows "
            f"{rows[0]} and {rows[1]}",
            f"give each pose its own {col}",
        )


def read_pose_file(path: Path) -> PoseFile:
    """Read and check a poses file (see the module docstring); one-line errors name the row
    (rows count from 1, the first data row)."""
    table = _load(path)
    table = table.rename(columns={k: v for k, v in POSE_ALIASES.items() if k in table.columns})
    table.columns = [str(c).strip() for c in table.columns]
    missing = [c for c in _REQUIRED if c not in table.columns]
    if missing:
        raise ParameterError(f"poses file '{path}' lacks column(s) {', '.join(missing)}", _FIX)
    if table.empty:
        raise ParameterError(f"poses file '{path}' has no poses", _FIX)
    out = pd.DataFrame(index=range(len(table)))
    table = table.reset_index(drop=True)
    for col in _NUMERIC:
        if col in table.columns:
            out[col] = _numbers(path, table, col)
    for col, (lo, hi, want) in _RANGES.items():
        if col in out.columns:
            v = out[col].to_numpy()
            _check_range(path, col, v, (v >= lo) & (v <= hi), want)
    if "tilt" in out.columns:
        t = out["tilt"].to_numpy()
        _check_range(path, "tilt", t, (t >= 0) & (t < 90), "[0, 90) degrees from nadir")
    if "altitude" in out.columns:
        a = out["altitude"].to_numpy()
        _check_range(path, "altitude", a, a > 0, "(0, inf) metres above the ground")
    if ("target_lon" in out.columns) != ("target_lat" in out.columns):
        raise ParameterError(
            f"poses file '{path}' has only one of target_lon, target_lat", "give both or neither"
        )
    for col in ("image", "sample_id"):
        if col in table.columns:
            text = table[col].astype(object)
            out[col] = text.where(text.notna() & (text.astype(str).str.strip() != ""), None)
            out[col] = out[col].map(lambda s: None if s is None else str(s).strip())
            _unique(path, out, col)
    return PoseFile(path, out, hash_file(path))


def ground_points(
    table: pd.DataFrame, default_height_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(lon, lat, distance from the camera in metres) of the point each pose's optical axis
    meets: ``target_lon/target_lat`` when given, else ``altitude * tan(tilt)`` ahead along the
    true heading (geodesic, WGS84), the camera position itself for tilt 0."""
    n = len(table)
    lon = table["lon"].to_numpy(dtype=float)
    lat = table["lat"].to_numpy(dtype=float)
    heading = table["heading"].to_numpy(dtype=float)
    tilt = table["tilt"].to_numpy(dtype=float) if "tilt" in table.columns else np.zeros(n)
    alt = table["altitude"].to_numpy(dtype=float) if "altitude" in table.columns else np.zeros(n)
    alt = np.where(np.isfinite(alt), alt, default_height_m)
    ahead = alt * np.tan(np.deg2rad(np.nan_to_num(tilt)))
    glon, glat = lon.copy(), lat.copy()
    moved = ahead > 0
    if moved.any():
        flon, flat, _ = _GEOD.fwd(lon[moved], lat[moved], heading[moved], ahead[moved])
        glon[moved], glat[moved] = flon, flat
    if "target_lon" in table.columns:
        tlon = table["target_lon"].to_numpy(dtype=float)
        tlat = table["target_lat"].to_numpy(dtype=float)
        has = np.isfinite(tlon) & np.isfinite(tlat)
        glon[has], glat[has] = tlon[has], tlat[has]
        if has.any():
            _, _, d = _GEOD.inv(lon[has], lat[has], tlon[has], tlat[has])
            ahead = ahead.copy()
            ahead[has] = d
    return glon, glat, np.asarray(ahead, dtype=float)
