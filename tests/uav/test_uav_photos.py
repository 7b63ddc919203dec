"""poses-from-images' reading of drone photos: EXIF GPS, DJI XMP, headings, tilt, intrinsics.

The photos are written here (tests/uav/photo_support.py) with known values; every expected
number is written down or computed in the test from those values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.uav.exif import read_photo_meta, xmp_packet, xmp_values
from bearing_data.uav.photos import PHOTO_POSE_COLUMNS, poses_from_images
from bearing_data.validation.tables import read_csv_table, validate_csv
from tests.uav.photo_support import write_photo, xmp_segment

RGB = np.random.default_rng(3).integers(0, 256, (240, 320, 3), dtype=np.uint8)
LAT, LON = 35.67130912974288, 139.6923850849417
DJI = {
    "GpsLatitude": LAT,
    "GpsLongitude": LON,
    "RelativeAltitude": 100.2,
    "AbsoluteAltitude": 140.5,
    "GimbalYawDegree": -12.5,
    "GimbalPitchDegree": -60.0,
    "FlightYawDegree": 10.0,
}


def _one(tmp_path: Path, **kw: object) -> dict[str, object]:
    write_photo(tmp_path / "in" / "p.jpg", RGB, **kw)  # type: ignore[arg-type]
    out = tmp_path / "poses.csv"
    report = poses_from_images(tmp_path / "in", out)
    assert report.poses == 1 and not report.skipped
    assert validate_csv("poses", out) == []
    row: dict[str, object] = read_csv_table("poses", out).iloc[0].to_dict()
    return row


def test_dji_xmp_gives_position_heading_tilt_altitude(tmp_path: Path) -> None:
    # EXIF GPS 0.001 deg away: the XMP's full-precision position wins
    row = _one(tmp_path, lat=LAT + 1e-3, lon=LON, dji=DJI, focal_mm=4.5, focal_plane_px_per_mm=50)
    assert row["lat"] == LAT and row["lon"] == LON
    assert row["heading"] == pytest.approx(347.5, abs=1e-12)
    assert row["heading_source"] == "gimbal_yaw"
    assert row["tilt"] == pytest.approx(30.0)
    assert row["altitude"] == pytest.approx(100.2) and row["absolute_altitude"] == 140.5
    # sensor 320 px / 50 px per mm = 6.4 mm wide; fx = f * width / sensor width
    assert row["sensor_width_mm"] == pytest.approx(6.4)
    assert row["fx_px"] == pytest.approx(4.5 * 320 / 6.4) and row["fy_px"] == row["fx_px"]
    assert (row["cx_px"], row["cy_px"]) == (160.0, 120.0)
    assert row["hfov_deg"] == pytest.approx(math.degrees(2 * math.atan(160 / 225)))


def test_xmp_values_as_child_elements_too(tmp_path: Path) -> None:
    row = _one(tmp_path, dji=DJI, xmp_as_elements=True)
    assert (row["lat"], row["lon"], row["tilt"]) == (LAT, LON, pytest.approx(30.0))


def test_exif_only_photo(tmp_path: Path) -> None:
    row = _one(tmp_path, lat=-33.5, lon=-70.25, img_direction=33.25, focal_35mm=24)
    # degrees, minutes and seconds (1e-6 s) back to degrees: within 1e-9 deg
    assert row["lat"] == pytest.approx(-33.5, abs=1e-9)
    assert row["lon"] == pytest.approx(-70.25, abs=1e-9)
    assert row["heading"] == pytest.approx(33.25) and row["heading_source"] == "gps_img_direction"
    assert math.isnan(float(row["tilt"]))  # type: ignore[arg-type]
    diag = math.hypot(320, 240) / math.hypot(36, 24)  # 35 mm equivalent: by the diagonal
    assert row["fx_px"] == pytest.approx(24 * diag)


def test_flight_yaw_when_no_gimbal_yaw_and_declination(tmp_path: Path) -> None:
    dji = {k: v for k, v in DJI.items() if k != "GimbalYawDegree"} | {"FlightYawDegree": 350.0}
    write_photo(tmp_path / "in" / "p.jpg", RGB, dji=dji)
    out = tmp_path / "poses.csv"
    poses_from_images(tmp_path / "in", out, declination=15.0)
    row = read_csv_table("poses", out).iloc[0]
    assert row["heading_source"] == "flight_yaw"
    assert row["heading"] == pytest.approx(5.0)  # 350 + 15, wrapped
    assert row["declination_deg"] == 15.0


def test_photos_without_gps_or_heading_are_listed_and_skipped(tmp_path: Path) -> None:
    src = tmp_path / "in"
    write_photo(src / "good.jpg", RGB, dji=DJI)
    write_photo(src / "sub" / "nogps.JPG", RGB, img_direction=10.0)
    write_photo(src / "noheading.jpg", RGB, lat=LAT, lon=LON)
    up = DJI | {"GimbalPitchDegree": 5.0}
    write_photo(src / "up.jpg", RGB, dji=up)
    (src / "notes.txt").write_text("not a photo")
    out = tmp_path / "poses.csv"
    report = poses_from_images(src, out)
    assert report.poses == 1
    assert sorted(report.skipped) == ["noheading.jpg", "sub/nogps.JPG", "up.jpg"]
    assert "no GPS position" in report.skipped["sub/nogps.JPG"]
    assert "no heading" in report.skipped["noheading.jpg"]
    assert "does not look down" in report.skipped["up.jpg"]
    table = read_csv_table("poses", out)
    assert list(table.columns) == list(PHOTO_POSE_COLUMNS) and list(table["image"]) == ["good.jpg"]


def test_no_photo_with_a_pose_writes_nothing(tmp_path: Path) -> None:
    write_photo(tmp_path / "in" / "a.jpg", RGB)
    with pytest.raises(DatasetError, match=r"none of the 1 photos .* has a pose .*a\.jpg"):
        poses_from_images(tmp_path / "in", tmp_path / "poses.csv")
    assert not (tmp_path / "poses.csv").exists()
    with pytest.raises(ParameterError, match="--declination 200"):
        poses_from_images(tmp_path / "in", tmp_path / "poses.csv", declination=200)


def test_xmp_packet_walks_segments_and_refuses_entities(tmp_path: Path) -> None:
    path = write_photo(tmp_path / "a.jpg", RGB, lat=LAT, lon=LON)
    assert xmp_packet(path.read_bytes()) is None
    seg = xmp_segment({"GpsLatitude": "1.5"})
    data = path.read_bytes()
    packet = xmp_packet(data[:2] + seg + data[2:])
    assert packet is not None and xmp_values(packet) == {"GpsLatitude": "1.5"}
    evil = b'<!DOCTYPE x [<!ENTITY a "aaaa">]><x>&a;</x>'
    assert xmp_values(evil) == {}
    assert read_photo_meta(data).dji == {}
