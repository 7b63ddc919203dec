"""``export-poses``: every sample's UAV camera pose as KML (Google Earth) or CSV/JSON.

The KML (2.2 namespace) holds one Placemark per sample, named by sample id, with a
``<Camera>``: the camera's longitude and latitude (it sits behind the pose centre when tilted),
altitude, heading (from *true* north), tilt (KML's convention: 0 = looking straight down, the
same as ours), roll 0 and the altitude mode; ``<gx:horizFov>`` gives the field of view
(Google Earth uses it inside tours; set it in Google Earth Studio by hand otherwise), and a
``<Point>`` marks the ground point the optical axis meets. Fly to each placemark and capture
the view to get the matching UVP; ``attach-uav`` takes the captures back.

The camera is the one recorded in the sample JSON's ``uav`` object when there is one, else the
one ``render`` would use (tilt drawn from the sample's UAV seed, the recipe's height).

Altitude: ``relativeToGround`` (default) gives the camera height above the ground under it, which
Google Earth adds to its own terrain; ``absolute`` adds the ground height read from the dataset's
DSM (metres in the DSM's datum: above sea level for a real DSM, 0 for the synthetic cities).
"""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
import rasterio
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.dataset import read_city_record, read_sample_json, select_split
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.io.codecs import PART_SUFFIX, write_atomic
from bearing_data.io.manifest import read_manifest
from bearing_data.io.staging import check_output_path
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.sources.georef import Georeference
from bearing_data.uav.spec import dataset_spec, sample_camera

__all__ = ["KML_NS", "POSE_COLUMNS", "PoseExport", "export_poses", "pose_table"]

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
AltitudeMode = Literal["relativeToGround", "absolute"]
Format = Literal["kml", "csv", "json"]

#: Columns of the CSV (and keys of the JSON poses), KML Camera fields first.
POSE_COLUMNS: tuple[str, ...] = (
    "sample_id", "longitude", "latitude", "altitude", "heading", "tilt", "roll",
    "altitudeMode", "fov_deg", "target_lon", "target_lat", "height_above_ground_m",
    "ground_height_m", "grid_heading_deg", "image_size_px", "city_id", "file", "camera_source",
)  # fmt: skip


@dataclass(frozen=True)
class PoseExport:
    path: Path
    poses: int
    fmt: str


def _read_dsm(root: Path, record: dict[str, Any]) -> NDArray[np.float32] | None:
    rel = record.get("dsm")
    if not rel or not (root / rel).is_file():
        return None
    with rasterio.open(root / rel) as ds:
        return np.asarray(ds.read(1), dtype=np.float32)


def pose_table(
    root: Path,
    *,
    altitude_mode: AltitudeMode = "relativeToGround",
    cities: list[str] | None = None,
    split: str | None = None,
) -> pd.DataFrame:
    """One row per sample with the columns of :data:`POSE_COLUMNS`."""
    if altitude_mode not in ("relativeToGround", "absolute"):
        raise ParameterError(
            f"--altitude-mode '{altitude_mode}' is unknown", "use relativeToGround or absolute"
        )
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(f"'{root}' is not a bearing-data dataset (no manifest.json)")
    manifest = read_manifest(root)
    recipe = manifest.get("recipe", {})
    spec = dataset_spec(root)
    seed = int(recipe.get("seed", 0))
    ext = str(recipe.get("output", {}).get("image_format", "jpg"))
    meta = read_table(root / layout.METADATA)
    if split is not None:
        try:
            meta = select_split(meta, split)
        except ParameterError as exc:  # a name that is no split selects nothing to export
            raise DatasetError(
                f"'{root}' has no samples to export ({exc.problem})", exc.fix
            ) from exc
    if cities:
        meta = meta[meta["city_id"].astype(str).isin(cities)]
    if meta.empty:
        raise DatasetError(f"'{root}' has no samples to export", "check --city and --split")
    rows: list[dict[str, Any]] = []
    for cid, group in meta.groupby("city_id", sort=True):
        record = read_city_record(root, str(cid))
        georef = Georeference.from_record(record["georeference"])
        dsm = _read_dsm(root, record)
        for json_rel in group["json_path"].astype(str):
            doc = read_sample_json(root, json_rel)
            cam_rec = (doc.get("uav") or {}).get("camera")
            source = "uav_json"
            if not cam_rec:
                cam, _ = sample_camera(doc, spec, seed, dsm)
                cam_rec = cam.to_record(georef, float(doc["true_heading_deg"]))
                source = "recipe"
            height = float(cam_rec["height_above_ground_m"])
            ground = float(cam_rec.get("ground_height_m", 0.0))
            lon, lat = cam_rec["position_lonlat"]
            rows.append(
                {
                    "sample_id": doc["sample_id"],
                    "longitude": float(lon),
                    "latitude": float(lat),
                    "altitude": height + (ground if altitude_mode == "absolute" else 0.0),
                    "heading": float(cam_rec["true_heading_deg"]),
                    "tilt": float(cam_rec["tilt_deg"]),
                    "roll": float(cam_rec.get("roll_deg", 0.0)),
                    "altitudeMode": altitude_mode,
                    "fov_deg": float(cam_rec["fov_deg"]),
                    "target_lon": float(doc["center_lonlat"][0]),
                    "target_lat": float(doc["center_lonlat"][1]),
                    "height_above_ground_m": height,
                    "ground_height_m": ground,
                    "grid_heading_deg": float(cam_rec["heading_deg"]),
                    "image_size_px": int(cam_rec["image_size_px"][0]),
                    "city_id": str(cid),
                    "file": f"{doc['sample_id']}.{ext}",
                    "camera_source": source,
                }
            )
    return pd.DataFrame(rows, columns=list(POSE_COLUMNS))


def _num(x: float) -> str:
    return f"{x:.9f}".rstrip("0").rstrip(".") if x != int(x) else str(int(x))


def _kml(table: pd.DataFrame, title: str) -> bytes:
    ET.register_namespace("", KML_NS)
    ET.register_namespace("gx", GX_NS)

    def el(parent: ET.Element, tag: str, text: str | None = None, ns: str = KML_NS) -> ET.Element:
        e = ET.SubElement(parent, f"{{{ns}}}{tag}")
        if text is not None:
            e.text = text
        return e

    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = el(kml, "Document")
    el(doc, "name", title)
    el(doc, "description", "UAV camera poses written by bearing-data export-poses: one "
       "Placemark per sample; double-click to fly to its Camera and capture the view.")  # fmt: skip
    for cid, group in table.groupby("city_id", sort=True):
        folder = el(doc, "Folder")
        el(folder, "name", str(cid))
        for r in group.to_dict(orient="records"):
            pm = el(folder, "Placemark")
            el(pm, "name", str(r["sample_id"]))
            cam = el(pm, "Camera")
            el(cam, "horizFov", _num(float(r["fov_deg"])), GX_NS)
            el(cam, "longitude", _num(float(r["longitude"])))
            el(cam, "latitude", _num(float(r["latitude"])))
            el(cam, "altitude", _num(round(float(r["altitude"]), 4)))
            el(cam, "heading", _num(round(float(r["heading"]), 6)))
            el(cam, "tilt", _num(round(float(r["tilt"]), 6)))
            el(cam, "roll", _num(float(r["roll"])))
            el(cam, "altitudeMode", str(r["altitudeMode"]))
            ext = el(pm, "ExtendedData")
            for key in ("fov_deg", "height_above_ground_m", "ground_height_m",
                        "grid_heading_deg", "image_size_px", "file"):  # fmt: skip
                data = el(ext, "Data")
                data.set("name", key)
                value = r[key]
                el(data, "value", value if isinstance(value, str) else _num(float(value)))
            point = el(pm, "Point")
            el(
                point,
                "coordinates",
                f"{_num(float(r['target_lon']))},{_num(float(r['target_lat']))},0",
            )
    ET.indent(kml, space=" ")
    buf = io.BytesIO()
    ET.ElementTree(kml).write(buf, encoding="UTF-8", xml_declaration=True)
    return buf.getvalue() + b"\n"


def export_poses(
    root: Path,
    out: Path,
    fmt: Format = "kml",
    *,
    altitude_mode: AltitudeMode = "relativeToGround",
    cities: list[str] | None = None,
    split: str | None = None,
) -> PoseExport:
    """Write the poses of a dataset's samples as ``kml``, ``csv`` or ``json`` (atomically)."""
    check_output_path(out, "--out")
    if fmt not in ("kml", "csv", "json"):
        raise ParameterError(f"--format '{fmt}' is unknown", "use kml, csv or json")
    table = pose_table(root, altitude_mode=altitude_mode, cities=cities, split=split)
    if fmt == "kml":
        data = _kml(table, f"{root.name} UAV poses")
    elif fmt == "csv":
        data = table_to_csv(table).encode()
    else:
        doc = {"format": "bearing-data-poses", "version": "1.0", "altitude_mode": altitude_mode,
               "columns": list(POSE_COLUMNS), "poses": table.to_dict(orient="records")}  # fmt: skip
        data = (json.dumps(doc, indent=1) + "\n").encode()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(out, data)
    except OSError as exc:
        Path(f"{out}{PART_SUFFIX}").unlink(missing_ok=True)
        raise OutputPathError(
            f"cannot write '{out}' ({exc.strerror or exc})", "choose a folder you can write to"
        ) from exc
    return PoseExport(out, len(table), fmt)
