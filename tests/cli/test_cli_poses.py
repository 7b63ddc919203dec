"""A real flight's way in: poses-from-images -> sample --poses -> attach-uav --poses ->
validate -> baseline feature-matching --view uav -> evaluate, and the bad input of
poses-from-images and sample --poses (one error line, nothing written).

The 50 photos are rotated crops of the city image written with EXIF GPS and DJI XMP
(tests/uav/photo_support.py); the labels are checked against the poses given, with lon/lat
computed independently (rasterio's transform of the city GeoTIFF and pyproj).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import rasterio
import yaml
from pyproj import Geod, Transformer

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    inputs,
    ok,
    run_case,
    write,
)
from tests.uav.photo_support import write_photo

COMMANDS = ("poses-from-images", "sample")
GEOD = Geod(ellps="WGS84")
PHOTO_W, PHOTO_H = 320, 240


def _photo(bgr: np.ndarray, u: float, v: float, heading: float, scale: float) -> np.ndarray:
    """The view of a nadir camera at city pixel (u, v) whose up points along ``heading``
    (grid), ``scale`` city pixels per photo pixel: an RGB photo."""
    c, s = math.cos(math.radians(heading)), math.sin(math.radians(heading))
    m = np.array([[c, s], [-s, c]]) / scale  # city offset -> photo offset
    t = np.array([PHOTO_W / 2, PHOTO_H / 2]) - m @ np.array([u, v])
    out = cv2.warpAffine(bgr, np.hstack([m, t[:, None]]), (PHOTO_W, PHOTO_H),
                         flags=cv2.INTER_LINEAR)  # fmt: skip
    return np.ascontiguousarray(out[..., ::-1])


def test_a_50_photo_flight_end_to_end(tmp_path: Path) -> None:
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(yaml.safe_dump({
        "name": "flight", "seed": 2, "sampling": {"per_block": 1},
        "cities": [{"id": "f1bc", "synthetic": {"seed": 7, "size": 768}}],
    }))  # fmt: skip
    root = tmp_path / "ds"
    ok("build", recipe, "--out", root)
    with rasterio.open(root / "cities" / "f1bc" / "rsi.tif") as city:
        bgr = np.ascontiguousarray(np.moveaxis(city.read(), 0, -1)[..., ::-1])
        tf, crs = city.transform, city.crs.to_string()
    to_wgs = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    rng = np.random.default_rng(11)
    given = {}
    for k in range(50):
        u, v = rng.uniform(150, 618, 2)
        lon, lat = to_wgs.transform(*(tf @ (u, v)))
        yaw = float(rng.uniform(-180, 180))  # DJI's gimbal yaw, true north
        conv = GEOD.inv(
            *to_wgs.transform(*(tf @ (u, v + 1))), *to_wgs.transform(*(tf @ (u, v - 1)))
        )[0]
        img = _photo(bgr, u, v, yaw - conv, 256 / PHOTO_H)
        name = f"DJI_{k:04d}.JPG"
        write_photo(tmp_path / "flight" / name, img, lat=lat, lon=lon, focal_35mm=24, dji={
            "GpsLatitude": float(lat), "GpsLongitude": float(lon), "GimbalYawDegree": yaw,
            "GimbalPitchDegree": -90.0, "RelativeAltitude": 98.5, "AbsoluteAltitude": 132.0,
        })  # fmt: skip
        given[name] = (float(lon), float(lat), yaw % 360)
    write_photo(tmp_path / "flight" / "no_gps.jpg", img)
    poses = tmp_path / "poses.csv"
    out = " ".join(ok("poses-from-images", tmp_path / "flight", "--out", poses).output.split())
    assert "wrote 50 poses" in out and "1 photos skipped" in out and "no_gps.jpg" in out
    out = " ".join(ok("sample", root, "--poses", poses).output.split())
    assert "poses: 50 sampled, 0 not sampled" in out
    out = ok("attach-uav", root, "--from", tmp_path / "flight", "--poses", poses).output
    out = " ".join(out.split())
    assert "attached 50 UAV images" in out
    ok("validate", root, "--deep")
    ok("baseline", "feature-matching", root, "--view", "uav", "--split", "all",
       "--out", tmp_path / "pred.csv")  # fmt: skip
    ok("evaluate", root, tmp_path / "pred.csv", "--split", "all", "--view", "uav",
       "--out", tmp_path / "eval")  # fmt: skip
    evaluation = json.loads((tmp_path / "eval" / "evaluation.json").read_text())
    # the photos show what their labels say: SIFT finds each at its pose and heading
    assert evaluation["n_evaluated"] == 50 and evaluation["failures"] == 0
    assert evaluation["overall"]["lsr"]["5"] == 100.0 and evaluation["overall"]["mhe_deg"] < 1.0

    meta = pd.read_csv(root / "metadata.csv", keep_default_na=False)
    assert len(meta) == 50 and (meta["uav_path"] != "").all()
    for json_path in meta["json_path"]:
        doc = json.loads((root / json_path).read_text())
        lon, lat, heading = given[doc["pose"]["image"]]
        glon, glat = to_wgs.transform(*(tf @ tuple(doc["center_px"])))
        assert GEOD.inv(glon, glat, lon, lat)[2] < 0.01  # metres
        d = abs(doc["true_heading_deg"] - heading) % 360
        assert min(d, 360 - d) < 1e-6
        capture = doc["uav"]["capture"]
        assert capture["pose_source"] == "sample_pose" and capture["file"] == doc["pose"]["image"]
        assert capture["crop_box_px"] == [40, 0, 280, 240] and capture["fit"] == "crop"
        assert doc["uav"]["camera"]["tilt_deg"] == 0.0
        assert doc["uav"]["camera"]["height_above_ground_m"] == 98.5


def _photo_without_gps(ctx: Ctx) -> Path:
    """A folder of one JPEG without GPS."""
    folder = inputs(ctx) / "photos"
    write_photo(folder / "a.jpg", np.zeros((32, 32, 3), np.uint8))
    return folder


def _flight_poses(ctx: Ctx) -> Path:
    """A poses file with one pose far outside the dataset (Paris)."""
    return write("poses.csv", "image,lon,lat,heading\na.jpg,2.35,48.85,10\n")(ctx)


CASES = [
    Case(
        "poses-from-images-not-folder",
        argv("poses-from-images", at("inputs/none"), "--out", at("poses.csv")),
        BAD_USAGE,
        ("is not a folder",),
    ),
    Case(
        "poses-from-images-no-gps",
        argv("poses-from-images", _photo_without_gps, "--out", at("poses.csv")),
        BAD_DATA,
        ("none of the 1 photos", "no GPS position"),
    ),
    Case(
        "poses-from-images-no-photos",
        argv("poses-from-images", lambda c: inputs(c), "--out", at("poses.csv")),
        BAD_DATA,
        ("no JPEG photo under",),
    ),
    Case(
        "poses-from-images-declination",
        argv("poses-from-images", lambda c: inputs(c), "--declination", 400),
        BAD_USAGE,
        ("--declination 400 is outside",),
    ),
    Case(
        "sample-poses-missing-columns",
        argv("sample", ds, "--poses", write("p.csv", "lon,heading\n1,2\n")),
        BAD_USAGE,
        ("lacks column(s) lat",),
    ),
    Case(
        "sample-poses-lat-out-of-range",
        argv("sample", ds, "--poses", write("p.csv", "lon,lat,heading\n139.7,91,0\n")),
        BAD_USAGE,
        ("row 1: lat 91 is outside [-90, 90]",),
    ),
    Case(
        "sample-poses-heading-not-numeric",
        argv("sample", ds, "--poses", write("p.csv", "lon,lat,heading\n139.7,35.6,NE\n")),
        BAD_USAGE,
        ("row 1: heading 'NE' is not a number",),
    ),
    Case(
        "sample-poses-outside-the-city",
        argv("sample", ds, "--poses", _flight_poses),
        BAD_DATA,
        ("none of the 1 poses", "outside_city 1"),
    ),
    Case(
        "sample-poses-missing-file",
        argv("sample", ds, "--poses", at("inputs/none.csv")),
        BAD_USAGE,
        ("does not exist",),
    ),
    Case(
        "sample-poses-with-per-block",
        argv("sample", ds, "--poses", _flight_poses, "--per-block", 3),
        BAD_USAGE,
        ("--per-block and --poses do not go together",),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
