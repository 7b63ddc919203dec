"""Contact sheet of UAV views: per sample, the map around the pose with both footprints and the
camera, the satellite-view patch, and the UVP.

By default the sheet shows the sample whose view leans most (tallest DSM object under the
patch times the tangent of its tilt) and evenly spaced others, so a tall-building case is
always in it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import rasterio
from numpy.typing import NDArray
from rasterio.windows import Window as RioWindow

from bearing_data import layout
from bearing_data.dataset import read_city_record
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.io.codecs import read_image
from bearing_data.io.tables import read_table
from bearing_data.preview.sheet import write_sheet

__all__ = ["pick_samples", "uav_contact_sheet", "write_uav_sheet"]

_SAT = (80, 255, 80)  # RGB
_UAV = (255, 150, 40)
_PANEL = 256


def _with_uav(meta: pd.DataFrame) -> pd.DataFrame:
    if "uav_path" not in meta.columns:
        raise DatasetError(
            "metadata.csv has no 'uav_path' column: the dataset has no UAV views",
            "run 'bearing-data render DATASET --view uav' (or attach-uav) first",
        )
    return meta[meta["uav_path"].fillna("").astype(str) != ""]


def _lean_scores(root: Path, rows: pd.DataFrame) -> NDArray[np.float64]:
    """Per sample: highest DSM value under its patch times tan(tilt) (metres of lean)."""
    scores = np.zeros(len(rows))
    for cid in rows["city_id"].astype(str).unique():
        record = read_city_record(root, cid)
        if not record.get("dsm"):
            continue
        with rasterio.open(root / record["dsm"]) as ds:
            dsm = ds.read(1)
        pooled = cv2.dilate(dsm, np.ones((9, 9), np.uint8))[::8, ::8]  # max over 8 px cells
        idx = np.flatnonzero(rows["city_id"].astype(str).to_numpy() == cid)
        for i in idx:
            r = rows.iloc[i]
            doc = json.loads((root / str(r["json_path"])).read_text())
            tilt = float(((doc.get("uav") or {}).get("camera") or {}).get("tilt_deg", 0.0))
            half = float(r["patch_size"]) / 2
            x0, x1 = int((r["u"] - half) // 8), int((r["u"] + half) // 8) + 1
            y0, y1 = int((r["v"] - half) // 8), int((r["v"] + half) // 8) + 1
            win = pooled[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)]
            top = float(win.max()) if win.size else 0.0
            scores[i] = top * math.tan(math.radians(tilt))
    return scores


def pick_samples(root: Path, n: int = 4, sample_ids: list[str] | None = None) -> pd.DataFrame:
    """Rows to show: the given ids, else the most leaning view plus evenly spaced others."""
    if n < 1:
        raise ParameterError(f"--n is {n}", "show at least one sample")
    rows = _with_uav(read_table(root / layout.METADATA)).reset_index(drop=True)
    if rows.empty:
        raise DatasetError("no sample has a UAV view", "run 'bearing-data render' first")
    if sample_ids:
        pos = {s: i for i, s in enumerate(rows["sample_id"].astype(str))}
        missing = [s for s in sample_ids if s not in pos]
        if missing:
            raise DatasetError(f"sample '{missing[0]}' has no UAV view", "pick ids with uav_path")
        return rows.iloc[[pos[s] for s in sample_ids]]
    best = int(np.argmax(_lean_scores(root, rows)))
    others = [int(i) for i in np.linspace(0, len(rows) - 1, n + 1).round()[:-1] if i != best]
    return rows.iloc[[best, *others[: n - 1]]]


def _map_panel(root: Path, doc: dict[str, Any], size: int) -> NDArray[np.uint8]:
    """The city image around both footprints and the camera, footprints drawn on it."""
    sat = np.asarray(doc["footprint_px"], float)
    cam = doc["uav"]["camera"] if doc.get("uav") and doc["uav"].get("camera") else None
    pts = [sat]
    if cam is not None:
        pts += [np.asarray(cam["footprint_px"], float), np.asarray([cam["position_px"]], float)]
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    side = float(max(hi - lo)) * 1.15 + 16
    cx, cy = (lo + hi) / 2
    x0, y0 = math.floor(cx - side / 2), math.floor(cy - side / 2)
    s = math.ceil(side)
    record = read_city_record(root, str(doc["city_id"]))
    with rasterio.open(root / record["image"]) as ds:
        cx0, cy0 = max(x0, 0), max(y0, 0)
        cx1, cy1 = min(x0 + s, ds.width), min(y0 + s, ds.height)
        crop = np.zeros((s, s, 3), np.uint8)  # black outside the city, as the views are
        if cx1 > cx0 and cy1 > cy0:
            data = ds.read(indexes=[1, 2, 3], window=RioWindow(cx0, cy0, cx1 - cx0, cy1 - cy0))
            crop[cy0 - y0 : cy1 - y0, cx0 - x0 : cx1 - x0] = np.moveaxis(data, 0, -1)
    scale = size / s
    panel = np.ascontiguousarray(
        cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA), dtype=np.uint8
    )

    def px(p: NDArray[np.float64]) -> NDArray[np.int32]:
        return np.asarray(((p - [x0, y0]) * scale).round(), dtype=np.int32)

    cv2.polylines(panel, [px(sat)], True, _SAT, 2, cv2.LINE_AA)
    if cam is not None:
        foot = px(np.asarray(cam["footprint_px"], float))
        cv2.polylines(panel, [foot], True, _UAV, 2, cv2.LINE_AA)
        c = px(np.asarray(cam["position_px"], float))
        target = px(np.asarray(doc["center_px"], float))
        cv2.circle(panel, (int(c[0]), int(c[1])), 5, _UAV, -1, cv2.LINE_AA)
        cv2.line(panel, (int(c[0]), int(c[1])), (int(target[0]), int(target[1])), _UAV, 1,
                 cv2.LINE_AA)  # fmt: skip
        top = (int(foot[0][0]), int(foot[0][1])), (int(foot[1][0]), int(foot[1][1]))
        cv2.line(panel, top[0], top[1], (255, 255, 255), 3, cv2.LINE_AA)  # the UVP's top edge
    return panel


def _label(img: NDArray[np.uint8], text: str, colour: tuple[int, int, int]) -> None:
    """Text on a darkened band at the top of a panel."""
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    band = img[: h + 12, : w + 12]
    band[...] = (band * 0.35).astype(np.uint8)
    cv2.putText(img, text, (6, h + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)


def uav_contact_sheet(
    root: Path, n: int = 4, sample_ids: list[str] | None = None
) -> NDArray[np.uint8]:
    """RGB sheet, one row per sample: map with footprints (satellite green, UAV orange, UVP
    top edge white, camera dot), satellite-view patch, UVP."""
    rows = pick_samples(root, n, sample_ids)
    out_rows = []
    for _, r in rows.iterrows():
        doc = json.loads((root / str(r["json_path"])).read_text())
        cam = (doc.get("uav") or {}).get("camera") or {}
        panel = _map_panel(root, doc, _PANEL)
        sat = np.asarray(
            cv2.resize(read_image(root / str(r["sat_path"]), rgb=True), (_PANEL, _PANEL)), np.uint8
        )
        uvp = np.asarray(
            cv2.resize(read_image(root / str(r["uav_path"]), rgb=True), (_PANEL, _PANEL)), np.uint8
        )
        _label(panel, str(r["sample_id"]), (255, 255, 255))
        _label(sat, f"satellite  heading {float(r['heading_deg']):.0f}", _SAT)
        src = str((doc.get("uav") or {}).get("source", "uav"))
        tilt = f"tilt {float(cam['tilt_deg']):.1f}" if cam else "no camera"
        _label(uvp, f"UAV ({src})  {tilt}", _UAV)
        gap = np.full((_PANEL, 6, 3), 255, np.uint8)
        out_rows.append(np.hstack([panel, gap, sat, gap, uvp]))
    sep = np.full((6, out_rows[0].shape[1], 3), 255, np.uint8)
    stacked = [x for row in out_rows for x in (row, sep)][:-1]
    return np.ascontiguousarray(np.vstack(stacked))


def write_uav_sheet(root: Path, out: Path, n: int = 4, sample_ids: list[str] | None = None) -> Path:
    """Write the UAV contact sheet as PNG."""
    return write_sheet(out, "uav.png", lambda: uav_contact_sheet(root, n, sample_ids))
