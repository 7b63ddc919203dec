"""``poses-from-images``: the poses table of a folder of drone photos (EXIF GPS + DJI XMP), the
input of ``sample --poses`` and ``attach-uav --poses`` (schemas/poses.schema.json).

Per photo: position from DJI's ``GpsLatitude``/``GpsLongitude`` (full precision), else the EXIF
GPS IFD; heading from ``GimbalYawDegree``, else ``FlightYawDegree``, else ``GPSImgDirection``,
plus ``declination`` when the headings are magnetic (true = magnetic + declination), wrapped to
[0, 360); tilt from nadir = 90 + ``GimbalPitchDegree`` (pitch -90 looks straight down);
altitude = ``RelativeAltitude`` (metres above the take-off point, taken as the height above the
ground), ``AbsoluteAltitude`` (or the EXIF GPS altitude) kept beside it; intrinsics in pixels of
the photo from the focal length and the sensor size (EXIF focal plane resolution), else from
``FocalLengthIn35mmFilm`` (35 mm equivalent, by the diagonal: 43.27 mm). A photo without a
position or a heading, or one looking at or above the horizon, is listed with why and skipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import wrap_degrees
from bearing_data.io.codecs import write_atomic
from bearing_data.io.staging import check_output_path
from bearing_data.io.tables import table_to_csv
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.uav.exif import PhotoMeta, read_photo_meta

__all__ = ["PHOTO_POSE_COLUMNS", "PhotoPoses", "photo_pose", "poses_from_images"]

PHOTO_SUFFIXES = (".jpg", ".jpeg")
#: Diagonal of a 36 x 24 mm frame: what a 35 mm equivalent focal length is relative to.
FULL_FRAME_DIAGONAL_MM = math.hypot(36.0, 24.0)

#: Columns of the poses table, in order (schemas/poses.schema.json).
PHOTO_POSE_COLUMNS: tuple[str, ...] = (
    "image", "lon", "lat", "heading", "tilt", "altitude", "absolute_altitude",
    "heading_source", "declination_deg", "gimbal_yaw_deg", "gimbal_pitch_deg", "flight_yaw_deg",
    "width_px", "height_px", "focal_length_mm", "focal_length_35mm", "sensor_width_mm",
    "sensor_height_mm", "fx_px", "fy_px", "cx_px", "cy_px", "hfov_deg",
)  # fmt: skip


@dataclass
class PhotoPoses:
    """What ``poses_from_images`` did: the table it wrote, and every photo it skipped, with why."""

    out: Path
    poses: int = 0
    skipped: dict[str, str] = field(default_factory=dict)


def _intrinsics(m: PhotoMeta) -> dict[str, float | None]:
    """fx, fy (pixels of this photo), principal point at the centre, horizontal FOV."""
    fx = fy = None
    if m.focal_length_mm and m.sensor_width_mm and m.sensor_height_mm:
        fx = m.focal_length_mm * m.width / m.sensor_width_mm
        fy = m.focal_length_mm * m.height / m.sensor_height_mm
    elif m.focal_length_35mm:
        fx = fy = m.focal_length_35mm * math.hypot(m.width, m.height) / FULL_FRAME_DIAGONAL_MM
    return {
        "fx_px": fx,
        "fy_px": fy,
        "cx_px": m.width / 2 if fx else None,
        "cy_px": m.height / 2 if fx else None,
        "hfov_deg": math.degrees(2 * math.atan(m.width / 2 / fx)) if fx else None,
    }


def photo_pose(name: str, m: PhotoMeta, declination: float = 0.0) -> dict[str, Any] | str:
    """A photo's row of the poses table, or why it has none."""
    lat = m.dji_number("GpsLatitude")
    lon = m.dji_number("GpsLongitude", "GpsLongtitude")  # some DJI firmware spells it so
    if lat is None or lon is None:
        lat, lon = m.gps_lat, m.gps_lon
    if lat is None or lon is None:
        return "no GPS position (no EXIF GPS latitude/longitude, no DJI GpsLatitude)"
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        return f"GPS position lat {lat:g}, lon {lon:g} is not a WGS84 position"
    yaw, flight = m.dji_number("GimbalYawDegree"), m.dji_number("FlightYawDegree")
    pitch = m.dji_number("GimbalPitchDegree")
    sources = (("gimbal_yaw", yaw), ("flight_yaw", flight), ("gps_img_direction", m.img_direction))
    source, heading = next(((s, h) for s, h in sources if h is not None), ("", None))
    if heading is None:
        return "no heading (no GimbalYawDegree, FlightYawDegree or GPSImgDirection)"
    tilt = None
    if pitch is not None:
        tilt = max(90.0 + pitch, 0.0) if pitch >= -91.0 else None
        if tilt is None or tilt >= 90.0:
            return f"gimbal pitch {pitch:g} deg does not look down (tilt from nadir 0-90 deg)"
    rel = m.dji_number("RelativeAltitude")
    absolute = m.dji_number("AbsoluteAltitude")
    return {
        "image": name,
        "lon": lon,
        "lat": lat,
        "heading": float(wrap_degrees(heading + declination)),
        "tilt": tilt,
        "altitude": rel if rel is not None and rel > 0 else None,
        "absolute_altitude": absolute if absolute is not None else m.gps_altitude,
        "heading_source": source,
        "declination_deg": declination,
        "gimbal_yaw_deg": yaw,
        "gimbal_pitch_deg": pitch,
        "flight_yaw_deg": flight,
        "width_px": m.width,
        "height_px": m.height,
        "focal_length_mm": m.focal_length_mm,
        "focal_length_35mm": m.focal_length_35mm,
        "sensor_width_mm": m.sensor_width_mm,
        "sensor_height_mm": m.sensor_height_mm,
        **_intrinsics(m),
    }


def poses_from_images(
    src: Path, out: Path, *, declination: float = 0.0, progress: Progress | None = None
) -> PhotoPoses:
    """Write the poses table of the JPEG photos under ``src`` (searched recursively) to
    ``out`` (CSV, atomically); see the module docstring. ``image`` is each photo's path
    relative to ``src``, as ``attach-uav --from SRC --poses OUT`` finds it."""
    progress = progress or NULL_PROGRESS
    if not src.is_dir():
        raise ParameterError(f"'{src}' is not a folder", "give the folder of drone photos")
    if not (math.isfinite(declination) and -180.0 <= declination <= 180.0):
        raise ParameterError(
            f"--declination {declination:g} is outside [-180, 180] degrees",
            "give the magnetic declination (east positive) in degrees",
        )
    check_output_path(out, "--out")
    photos = sorted(p for p in src.rglob("*") if p.is_file() and p.suffix.lower() in PHOTO_SUFFIXES)
    if not photos:
        raise DatasetError(f"no JPEG photo under '{src}'", "give the folder of drone photos")
    report = PhotoPoses(out)
    rows: list[dict[str, Any]] = []
    progress.start("reading photo metadata", len(photos))
    for p in photos:
        name = p.relative_to(src).as_posix()
        try:
            row = photo_pose(name, read_photo_meta(p.read_bytes()), declination)
        except (OSError, ValueError) as exc:
            row = f"unreadable ({exc})"
        if isinstance(row, str):
            report.skipped[name] = row
        else:
            rows.append(row)
        progress.advance(1)
    if not rows:
        first = next(iter(report.skipped.items()))
        raise DatasetError(
            f"none of the {len(photos)} photos under '{src}' has a pose ({first[0]}: {first[1]})",
            "give photos with EXIF GPS (or DJI XMP) and a heading",
        )
    table = pd.DataFrame(rows, columns=list(PHOTO_POSE_COLUMNS))
    for col in table.columns:
        if col not in ("image", "heading_source", "width_px", "height_px"):
            table[col] = table[col].astype(float)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, table_to_csv(table).encode())
    report.poses = len(table)
    return report
