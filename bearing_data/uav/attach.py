"""``attach-uav``: externally captured or rendered UAV images attached to a dataset's samples.

Images are matched to samples by file name (``{sample_id}.jpg|jpeg|png`` anywhere under the
folder) or through a poses table (CSV or JSON: one row per image with ``file``, ``lon``,
``lat``, ``heading`` and optionally ``tilt``, ``altitude``, or ``target_lon``/``target_lat``),
each pose going to the nearest sample within a distance and heading tolerance. Every image is
decoded and checked, fitted to the patch size (centre crop then resize, resize, or refused),
and staged at ``uav/{city}/{block}/{sample_id}.{ext}``; the sample JSON's ``uav`` object records
the source file, its size and hash, the fit and the match.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.dataset import read_city_record, read_sample_json, update_sample_json
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import angle_difference
from bearing_data.io.codecs import decode_image, encode_image, json_bytes, sha256_hex, write_atomic
from bearing_data.io.manifest import read_manifest, update_manifest
from bearing_data.io.staging import check_output_path, staged
from bearing_data.io.tables import read_table
from bearing_data.sources.georef import Georeference
from bearing_data.uav.camera import UavCamera
from bearing_data.uav.dataset import UAV_SCHEMA_VERSION, write_uav_paths
from bearing_data.uav.spec import dataset_spec, manifest_section

__all__ = ["AttachReport", "Fit", "attach_uav", "fit_image", "read_poses"]

Fit = Literal["crop", "resize", "error"]
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
_EARTH_M_PER_DEG = 111_320.0


@dataclass
class AttachReport:
    """What ``attach_uav`` did: attached samples, and every file it could not use, with why."""

    root: Path
    attached: dict[str, str] = field(default_factory=dict)  # sample id -> source file
    unmatched: list[str] = field(default_factory=list)  # files matching no sample
    rejected: dict[str, str] = field(default_factory=dict)  # file -> reason
    without_uav: int = 0  # samples of the touched cities left without a UVP
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "attached": len(self.attached),
            "unmatched_files": self.unmatched,
            "rejected_files": self.rejected,
            "samples_without_uav": self.without_uav,
        }


def fit_image(
    img: NDArray[np.uint8], size: int, fit: Fit
) -> tuple[NDArray[np.uint8], list[int] | None]:
    """An image fitted to ``size`` square, and the crop box [x0, y0, x1, y1] used (or None).

    ``crop``: the centred square of the shorter side, then resized; ``resize``: the whole
    image resized (aspect not kept); ``error``: only images already ``size`` square pass.
    """
    h, w = img.shape[:2]
    if (h, w) == (size, size):
        return img, None
    if fit == "error":
        raise ValueError(f"{w}x{h} px, not {size}x{size} (fit: error)")
    box: list[int] | None = None
    if fit == "crop" and w != h:
        s = min(w, h)
        x0, y0 = (w - s) // 2, (h - s) // 2
        box = [x0, y0, x0 + s, y0 + s]
        img = img[y0 : y0 + s, x0 : x0 + s]
    interp = cv2.INTER_AREA if min(img.shape[:2]) > size else cv2.INTER_LINEAR
    out = cv2.resize(img, (size, size), interpolation=interp)
    return np.asarray(out, dtype=np.uint8), box


_POSE_ALIASES = {
    "longitude": "lon",
    "lng": "lon",
    "latitude": "lat",
    "heading_deg": "heading",
    "true_heading_deg": "heading",
    "tilt_deg": "tilt",
    "image": "file",
    "path": "file",
    "altitude_m": "altitude",
}


def read_poses(path: Path) -> pd.DataFrame:
    """A poses table (CSV, JSON list of objects or ``{"poses": [...]}``) with canonical columns
    ``file, lon, lat, heading`` (+ ``tilt``, ``altitude``, ``target_lon``, ``target_lat``)."""
    if not path.is_file():
        raise ParameterError(f"poses file '{path}' does not exist", "check the --poses path")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            rows = data.get("poses", data) if isinstance(data, dict) else data
            table = pd.DataFrame(rows)
        else:
            table = pd.read_csv(path)
    except (OSError, ValueError, json.JSONDecodeError) as exc:
        raise ParameterError(
            f"cannot read poses file '{path}' ({exc})", "give a CSV or JSON"
        ) from exc
    table = table.rename(columns={k: v for k, v in _POSE_ALIASES.items() if k in table.columns})
    has_target = {"target_lon", "target_lat"} <= set(table.columns)
    need = {"file", "heading"} | (set() if has_target else {"lon", "lat"})
    missing = sorted(need - set(table.columns))
    if missing:
        raise ParameterError(
            f"poses file '{path}' lacks column(s) {', '.join(missing)}",
            "give file, lon, lat, heading (true, degrees) and optionally tilt, altitude",
        )
    return table


def _targets(poses: pd.DataFrame, default_height: float) -> tuple[NDArray[Any], NDArray[Any]]:
    """Ground points the poses look at: the camera position moved forward by
    altitude * tan(tilt) along the heading (or the given target_lon/target_lat)."""
    if {"target_lon", "target_lat"} <= set(poses.columns):
        return poses["target_lon"].to_numpy(float), poses["target_lat"].to_numpy(float)
    lon, lat = poses["lon"].to_numpy(float), poses["lat"].to_numpy(float)
    tilt = poses["tilt"].to_numpy(float) if "tilt" in poses.columns else np.zeros(len(poses))
    alt = (
        poses["altitude"].to_numpy(float)
        if "altitude" in poses.columns
        else np.full(len(poses), default_height)
    )
    ahead = alt * np.tan(np.deg2rad(np.nan_to_num(tilt)))
    h = np.deg2rad(poses["heading"].to_numpy(float))
    north, east = ahead * np.cos(h), ahead * np.sin(h)
    dlat = north / _EARTH_M_PER_DEG
    dlon = east / (_EARTH_M_PER_DEG * np.cos(np.deg2rad(lat)))
    return lon + dlon, lat + dlat


def _match(
    meta: pd.DataFrame, lon: float, lat: float, heading: float, tol_m: float, tol_deg: float
) -> tuple[int, float, float] | None:
    """Row position of the nearest sample within the tolerances (distance, then heading)."""
    m_lat = _EARTH_M_PER_DEG
    m_lon = _EARTH_M_PER_DEG * math.cos(math.radians(lat))
    dx = (meta["lon"].to_numpy(float) - lon) * m_lon
    dy = (meta["lat"].to_numpy(float) - lat) * m_lat
    dist = np.hypot(dx, dy)
    dh = angle_difference(meta["true_heading_deg"].to_numpy(float), heading)
    ok = (dist <= tol_m) & (dh <= tol_deg)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    best = idx[np.lexsort((dh[idx], dist[idx]))[0]]
    return int(best), float(dist[best]), float(dh[best])


def _own_samples(root: Path, meta: pd.DataFrame) -> dict[tuple[str, str], int]:
    """Row positions in ``meta`` of the samples made at given poses (``sample --poses``), by
    ("image", the pose's image) and ("pose_id", its sample_id column), from poses/report.csv."""
    path = root / layout.POSE_REPORT
    if not path.is_file():
        return {}
    report = read_table(path)
    report = report[report["status"].astype(str) == "sampled"]
    pos = {sid: i for i, sid in enumerate(meta["sample_id"].astype(str))}
    out: dict[tuple[str, str], int] = {}
    for col, kind in (("image", "image"), ("pose_id", "pose_id")):
        for key, sid in zip(report[col], report["sample_id"].astype(str), strict=True):
            if isinstance(key, str) and key and sid in pos:
                out[(kind, key)] = pos[sid]
    return out


_INTRINSIC_KEYS = ("fx_px", "fy_px", "cx_px", "cy_px")


def _intrinsics(row: dict[str, Any]) -> dict[str, Any] | None:
    """The photo's own intrinsics from its poses row (poses-from-images), or None."""
    vals = {k: row.get(k) for k in _INTRINSIC_KEYS}
    out = {k: float(v) for k, v in vals.items() if isinstance(v, float | int) and math.isfinite(v)}
    return {"source": out} if len(out) == len(_INTRINSIC_KEYS) else None


def _fitted(
    icpt: dict[str, Any], shape: tuple[int, ...], box: list[int] | None, size: int
) -> dict[str, Any]:
    """The intrinsics of the fitted image: the photo's, moved by the crop, scaled by the resize."""
    h, w = shape[:2]
    x0, y0, x1, y1 = box if box is not None else (0, 0, w, h)
    sx, sy = size / (x1 - x0), size / (y1 - y0)
    fx, fy, cx, cy = (icpt["source"][k] for k in _INTRINSIC_KEYS)
    fitted = {"fx_px": fx * sx, "fy_px": fy * sy, "cx_px": (cx - x0) * sx, "cy_px": (cy - y0) * sy}
    return {**icpt, "fitted": fitted}


def _files_by_id(src: Path, ids: set[str]) -> tuple[dict[str, Path], list[str]]:
    found: dict[str, Path] = {}
    unmatched: list[str] = []
    for p in sorted(src.rglob("*")):
        if not p.is_file() or p.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        if p.stem in ids and p.stem not in found:
            found[p.stem] = p
        else:
            unmatched.append(str(p.relative_to(src)))
    return found, unmatched


def _camera_record(
    doc: dict[str, Any], georef: Georeference, size: int, height: float, tilt: float
) -> dict[str, Any]:
    u, v = (float(c) for c in doc["center_px"])
    gsd = float(doc["meters_per_pixel"])
    cam = UavCamera(u, v, gsd, size, float(doc["heading_deg"]), tilt, height)
    return cam.to_record(georef, float(doc["true_heading_deg"]))


def _source_counts(
    root: Path, table: pd.DataFrame, cities: set[str], attached: set[str]
) -> dict[str, dict[str, int]]:
    """Rendered and captured UVPs per city after an attach (from the sample JSONs)."""
    out: dict[str, dict[str, int]] = {}
    for cid in sorted(cities):
        rows = table[(table["city_id"].astype(str) == cid) & (table["uav_path"] != "")]
        counts = {"rendered": 0, "captured": 0}
        for sid, rel in zip(rows["sample_id"].astype(str), rows["json_path"], strict=True):
            if sid in attached:
                counts["captured"] += 1
                continue
            uav = read_sample_json(root, str(rel)).get("uav") or {}
            counts["captured" if uav.get("source") == "captured" else "rendered"] += 1
        out[cid] = counts
    return out


def attach_uav(
    root: Path,
    src: Path,
    *,
    poses: Path | None = None,
    tolerance_m: float = 5.0,
    tolerance_deg: float = 10.0,
    fit: Fit | None = None,
    report_path: Path | None = None,
) -> AttachReport:
    """Attach the UAV images under ``src`` to the dataset's samples; see the module docstring.

    ``report_path``: also write the report (:meth:`AttachReport.to_dict`) there as JSON."""
    if report_path is not None:
        check_output_path(report_path, "--report")
    t0 = time.perf_counter()
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(f"'{root}' is not a bearing-data dataset (no manifest.json)")
    if not src.is_dir():
        raise ParameterError(f"--from '{src}' is not a folder", "give the folder of UAV images")
    if tolerance_m <= 0 or tolerance_deg <= 0:
        raise ParameterError(
            "tolerances must be positive", "e.g. --tolerance-m 5 --tolerance-deg 10"
        )
    manifest = read_manifest(root)
    recipe = manifest.get("recipe", {})
    spec = dataset_spec(root)
    fit = fit or spec.attach_fit
    if fit not in ("crop", "resize", "error"):
        raise ParameterError(f"--fit '{fit}' is unknown", "use crop, resize or error")
    ext = str(recipe.get("output", {}).get("image_format", "jpg"))
    quality = int(recipe.get("output", {}).get("jpeg_quality", 95))
    meta = read_table(root / layout.METADATA).reset_index(drop=True)
    report = AttachReport(root)

    # (row position in meta, source file, match details)
    chosen: dict[int, tuple[Path, dict[str, Any]]] = {}
    info: dict[str, Any]
    if poses is None:
        ids = set(meta["sample_id"].astype(str))
        found, report.unmatched = _files_by_id(src, ids)
        pos = {sid: i for i, sid in enumerate(meta["sample_id"].astype(str))}
        for sid, p in found.items():
            chosen[pos[sid]] = (p, {"pose_source": "sample_id"})
    else:
        table = read_poses(poses)
        default_h = spec.height_for(float(meta["patch_size"].iloc[0] * meta["gsd_m"].iloc[0]))
        tlon, tlat = _targets(table, default_h)
        dist_of: dict[int, float] = {}
        own = _own_samples(root, meta)
        for k, row in enumerate(table.to_dict(orient="records")):
            name = str(row["file"])
            row_pose = {
                key: (float(row[key]) if key != "file" else name)
                for key in ("file", "lon", "lat", "heading", "tilt", "altitude")
                if key in row and not (key != "file" and pd.isna(row[key]))
            }
            hit_own = own.get(("image", name))
            pose_id = row.get("sample_id")
            if hit_own is None and pose_id is not None and not pd.isna(pose_id):
                hit_own = own.get(("pose_id", str(pose_id)))
            if hit_own is not None:  # the sample made from this photo's own pose
                info = {"pose_source": "sample_pose", "pose": row_pose}
                if (icpt := _intrinsics({str(c): v for c, v in row.items()})) is not None:
                    info["intrinsics"] = icpt
                chosen[hit_own] = (Path(name) if Path(name).is_absolute() else src / name, info)
                dist_of[hit_own] = -1.0
                continue
            hit = _match(meta, tlon[k], tlat[k], float(row["heading"]), tolerance_m, tolerance_deg)
            if hit is None:
                report.unmatched.append(name)
                continue
            i, dist, dh = hit
            if i in chosen and dist_of[i] <= dist:
                report.unmatched.append(name)  # another image is nearer to that sample
                continue
            if i in chosen:
                report.unmatched.append(str(chosen[i][1]["pose"]["file"]))
            info = {"pose_source": "poses", "pose": row_pose, "match_distance_m": dist,
                    "match_heading_diff_deg": dh}  # fmt: skip
            p = Path(name) if Path(name).is_absolute() else src / name
            chosen[i] = (p, info)
            dist_of[i] = dist

    georefs: dict[str, Georeference] = {}
    paths: dict[str, str] = {}
    with staged(root) as stage:
        batch: list[tuple[str, bytes]] = []
        for i in sorted(chosen):
            p, info = chosen[i]
            sample = meta.iloc[i]
            label = str(p.relative_to(src)) if p.is_relative_to(src) else str(p)
            try:
                data = p.read_bytes()
            except OSError as exc:
                report.rejected[label] = f"unreadable ({exc.strerror or exc})"
                continue
            img = decode_image(data)
            if img is None:
                report.rejected[label] = "not a decodable JPEG/PNG"
                continue
            size = int(sample["patch_size"])
            try:
                fitted, box = fit_image(img, size, fit)
            except ValueError as exc:
                report.rejected[label] = str(exc)
                continue
            cid, sid = str(sample["city_id"]), str(sample["sample_id"])
            if cid not in georefs:
                georefs[cid] = Georeference.from_record(read_city_record(root, cid)["georeference"])
            json_rel = str(sample["json_path"])
            doc = read_sample_json(root, json_rel)
            block_id = f"{cid}_b{int(sample['block_x']):02d}_{int(sample['block_y']):02d}"
            rel = f"{layout.sample_dir('uav', cid, block_id)}/{sid}.{ext}"
            pose: dict[str, Any] = info.get("pose", {})
            height = float(
                pose.get("altitude", spec.height_for(size * float(doc["meters_per_pixel"])))
            )
            tilt = float(pose.get("tilt", 0.0)) if "pose" in info else None
            camera = None
            if tilt is not None:
                camera = _camera_record(doc, georefs[cid], size, height, tilt)
            elif isinstance(doc.get("uav"), dict) and doc["uav"].get("camera"):
                camera = doc["uav"]["camera"]  # the camera the sample's poses were exported with
            if "intrinsics" in info:
                info = {**info, "intrinsics": _fitted(info["intrinsics"], img.shape, box, size)}
            uav = {
                "schema_version": UAV_SCHEMA_VERSION,
                "image": f"{sid}.{ext}",
                "image_path": rel,
                "source": "captured",
                "size_px": size,
                "camera": camera,
                "photometric": None,
                "renderer": None,
                "capture": {
                    "file": label,
                    "sha256": sha256_hex(data),
                    "original_size_px": [int(img.shape[1]), int(img.shape[0])],
                    "fit": fit,
                    "crop_box_px": box,
                    **info,
                },
            }
            batch.append((rel, encode_image(fitted, ext, quality, bgr=True)))
            batch.append((json_rel, update_sample_json(doc, "uav", uav)))
            paths[sid] = rel
            report.attached[sid] = label
        stage.write_many(batch)
        if paths:
            touched = {str(meta.iloc[i]["city_id"]) for i in chosen}
            old = meta["uav_path"].fillna("").astype(str) if "uav_path" in meta else None
            keep = {} if old is None else {
                s: q for s, q in zip(meta["sample_id"].astype(str), old, strict=True) if q
            }  # fmt: skip
            table_out = write_uav_paths(stage, {**keep, **paths}, touched)
            mine = table_out["city_id"].astype(str).isin(touched)
            report.without_uav = int((table_out.loc[mine, "uav_path"] == "").sum())
            per_city = _source_counts(root, table_out, touched, set(paths))
            section = manifest_section(spec, per_city)
            # the photos' folder relative to the dataset, never an absolute path of this machine
            section["attach"] = {"source": layout.portable_path(src, root), **report.to_dict()}
            update_manifest(stage, {"uav": section})
    if not paths:
        why = "; ".join(f"{k}: {v}" for k, v in list(report.rejected.items())[:3])
        raise DatasetError(
            f"no UAV image under '{src}' could be attached"
            + (f" ({len(report.unmatched)} unmatched)" if report.unmatched else "")
            + (f" ({why})" if why else ""),
            "name files {sample_id}.jpg or pass --poses with lon, lat, heading per file",
        )
    report.seconds = time.perf_counter() - t0
    if report_path is not None:
        report_path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(report_path, json_bytes(report.to_dict(), indent=True))
    return report
