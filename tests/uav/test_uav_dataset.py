"""UAV views in a dataset: the dataset steps (build, render, attach-uav, export-poses,
export-reference --view uav, preview-uav) and their records, on a tiny synthetic city (768 px,
2 x 2 blocks, 4 poses per block).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pytest
from jsonschema import Draft202012Validator
from numpy.typing import NDArray
from typer.testing import CliRunner

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.errors import DatasetError, RecipeError
from bearing_data.export import export_reference
from bearing_data.preview import pick_samples, write_uav_sheet
from bearing_data.recipes import UavSpec, parse_recipe
from bearing_data.schemas import load_schema
from bearing_data.sources.georef import Georeference
from bearing_data.uav.attach import attach_uav, fit_image
from bearing_data.uav.dataset import render_dataset
from bearing_data.uav.poses import KML_NS, POSE_COLUMNS, export_poses
from bearing_data.uav.raycast import RENDERER_VERSION

Image = NDArray[np.uint8]


# ----------------------------------------------------------------------------- recipes
def tiny_recipe(uav: dict[str, Any] | None, per_block: int = 4) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "tiny-uav",
        "seed": 5,
        "sampling": {"per_block": per_block},
        "cities": [{"id": "u1bc", "synthetic": {"seed": 2, "size": 768}}],
    }
    if uav is not None:
        data["uav"] = uav
    return data


UAV_SECTION: dict[str, Any] = {"tilt_deg": [5, 30], "shadow": {"probability": 1.0}}


def test_recipe_uav_section(tmp_path: Path) -> None:
    assert parse_recipe(tiny_recipe(None), tmp_path).uav is None
    r = parse_recipe(tiny_recipe(UAV_SECTION), tmp_path)
    assert r.uav is not None and r.uav.tilt_deg == (5, 30)
    assert parse_recipe(r.to_dict(), tmp_path).uav == r.uav
    with pytest.raises(RecipeError, match=r"uav\.tilt_deg has its minimum above"):
        parse_recipe(tiny_recipe({"tilt_deg": [30, 5]}), tmp_path)
    with pytest.raises(RecipeError, match="unknown key 'fov'"):
        parse_recipe(tiny_recipe({"fov": 10}), tmp_path)
    with pytest.raises(RecipeError, match="greater than the maximum of 60"):
        parse_recipe(tiny_recipe({"tilt_deg": [0, 75]}), tmp_path)


# ----------------------------------------------------------------------------- datasets
def digest(root: Path, prefix: str = "") -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and str(p.relative_to(root)).startswith(prefix)
    }


@pytest.fixture(scope="module")
def uav_ds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("uav") / "ds"
    build(parse_recipe(tiny_recipe(UAV_SECTION), root.parent), root)
    return root


@pytest.fixture
def ds_copy(uav_ds: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "ds"
    shutil.copytree(uav_ds, dst)
    return dst


def meta_of(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / "metadata.csv", dtype=str, keep_default_na=False)


def sample_docs(root: Path) -> list[dict[str, Any]]:
    return [json.loads((root / p).read_text()) for p in meta_of(root)["json_path"]]


def test_build_renders_uav_views(uav_ds: Path) -> None:
    meta = meta_of(uav_ds)
    assert len(meta) == 16 and (meta["uav_path"] != "").all()
    manifest = json.loads((uav_ds / "manifest.json").read_text())
    assert manifest["uav"]["cities"]["u1bc"] == {"rendered": 16, "captured": 0, "dsm": True}
    assert manifest["recipe"]["uav"]["tilt_deg"] == [5, 30]
    validator = Draft202012Validator(load_schema("uav-camera"))
    for doc, uav_path in zip(sample_docs(uav_ds), meta["uav_path"], strict=True):
        uav = doc["uav"]
        assert not list(validator.iter_errors(uav))
        assert uav["image_path"] == uav_path and uav["source"] == "rendered"
        assert uav["renderer"]["version"] == RENDERER_VERSION
        stale = {**uav, "renderer": {**uav["renderer"], "version": 0}}
        assert list(validator.iter_errors(stale))  # the schema checks the version
        assert uav_path in manifest["files"]
        img = cv2.imread(str(uav_ds / uav_path))
        assert img is not None and img.shape == (256, 256, 3)
        cam = uav["camera"]
        assert 5 <= cam["tilt_deg"] <= 30 and cam["heading_deg"] == doc["heading_deg"]
        assert cam["true_heading_deg"] == doc["true_heading_deg"]
        assert cam["fov_deg"] == pytest.approx(doc["camera"]["fov_deg"])
        assert uav["photometric"]["shadow"] is not None  # probability 1 with a DSM


def _kinv(cam: dict[str, Any]) -> NDArray[np.float64]:
    k = cam["intrinsics"]
    return np.linalg.inv(np.array([[k["fx"], 0, k["cx"]], [0, k["fy"], k["cy"]], [0, 0, 1]]))


def _centre(cam: dict[str, Any]) -> NDArray[np.float64]:
    return np.asarray(-np.array(cam["extrinsics"]["R"]).T @ np.array(cam["extrinsics"]["t"]))


def _rays_to_city(
    doc: dict[str, Any], px: NDArray[np.float64], py: NDArray[np.float64]
) -> NDArray[np.float64]:
    """City pixels where the rays of UVP pixels meet the ground, from the JSON record alone."""
    cam = doc["uav"]["camera"]
    rot, c = np.array(cam["extrinsics"]["R"]), _centre(cam)
    d = (rot.T @ (_kinv(cam) @ np.vstack([px, py, np.ones_like(px)]))).T
    s = (cam["ground_height_m"] - c[2]) / d[:, 2]
    hit = c + s[:, None] * d
    u, v = doc["center_px"]
    gsd = cam["meters_per_pixel"]
    return np.column_stack([u + hit[:, 0] / gsd, v - hit[:, 1] / gsd])


def test_footprint_in_the_json_is_where_pixel_rays_land(uav_ds: Path) -> None:
    record = json.loads((uav_ds / "cities/u1bc/city.json").read_text())
    georef = Georeference.from_record(record["georeference"])
    rng = np.random.default_rng(0)
    for doc in sample_docs(uav_ds)[:6]:
        cam = doc["uav"]["camera"]
        centre = _centre(cam)
        assert np.allclose(centre, cam["position_local_m"], atol=1e-6)
        u, v = doc["center_px"]
        gsd = cam["meters_per_pixel"]

        poly = np.array(cam["footprint_px"], dtype=np.float64)
        n = 256.0
        corners = _rays_to_city(doc, np.array([0.0, n, n, 0.0]), np.array([0.0, 0.0, n, n]))
        assert np.allclose(corners, poly, atol=1e-6)
        t = rng.uniform(0, n, 8)
        edges = [(t, 0 * t), (n + 0 * t, t), (t, n + 0 * t), (0 * t, t)]
        contour = poly.astype(np.float32).reshape(-1, 1, 2)
        for px, py in edges:
            for x, y in _rays_to_city(doc, px, py):
                dist = cv2.pointPolygonTest(contour, (float(x), float(y)), True)
                assert abs(dist) < 1e-2  # on the polygon (float32 contour)
        for x, y in _rays_to_city(doc, rng.uniform(2, n - 2, 8), rng.uniform(2, n - 2, 8)):
            assert cv2.pointPolygonTest(contour, (float(x), float(y)), False) > 0
        lon, lat = georef.pixel_to_lonlat(poly[:, 0], poly[:, 1])
        assert np.allclose(np.column_stack([lon, lat]), cam["footprint_lonlat"], atol=1e-9)
        assert np.allclose(cam["position_px"], [u + centre[0] / gsd, v - centre[1] / gsd])


def test_uav_views_are_deterministic_and_order_free(uav_ds: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    build(parse_recipe(tiny_recipe(UAV_SECTION), tmp_path), again)
    assert digest(again, "uav/") == digest(uav_ds, "uav/")
    assert digest(again, "sat/") == digest(uav_ds, "sat/")
    # Building without UAV views, then rendering them, gives the same bytes and records.
    later = tmp_path / "later"
    build(parse_recipe(tiny_recipe(None), tmp_path), later)
    spec = parse_recipe(tiny_recipe(UAV_SECTION), tmp_path).uav
    report = render_dataset(later, spec=spec)
    assert report.total == 16 and report.with_dsm == {"u1bc": True}
    assert digest(later, "uav/") == digest(uav_ds, "uav/")
    assert [d["uav"] for d in sample_docs(later)] == [d["uav"] for d in sample_docs(uav_ds)]
    assert (meta_of(later)["uav_path"] == meta_of(uav_ds)["uav_path"]).all()


def test_render_per_block_and_overrides(ds_copy: Path, plain: UavSpec) -> None:
    spec = replace(plain, tilt_deg=(0.0, 0.0), per_block=2)
    render_dataset(ds_copy, spec=spec)
    meta = meta_of(ds_copy)
    has = meta["uav_path"] != ""
    assert has.sum() == 8 and (meta.loc[has, "sample_index"].astype(int) < 2).all()
    assert len(list((ds_copy / "uav").rglob("*.jpg"))) == 8
    docs = sample_docs(ds_copy)
    assert all("uav" not in d for d, h in zip(docs, has, strict=True) if not h)
    manifest = json.loads((ds_copy / "manifest.json").read_text())
    assert manifest["recipe"]["uav"]["per_block"] == 2
    assert manifest["recipe"]["uav"]["photometric"]["enabled"] is False


def test_render_with_a_user_dsm_and_flat_ground(
    ds_copy: Path, tmp_path: Path, plain: UavSpec, psnr: Callable[[Image, Image], float]
) -> None:
    from bearing_data.sources.city import write_geotiff

    record = json.loads((ds_copy / "cities/u1bc/city.json").read_text())
    georef = Georeference.from_record(record["georeference"])
    flat = tmp_path / "flat.tif"
    write_geotiff(flat, np.zeros((768, 768), np.float32), georef)
    report = render_dataset(ds_copy, dsm={"u1bc": flat}, spec=replace(plain, tilt_deg=(0, 0)))
    assert report.with_dsm == {"u1bc": True}
    doc = sample_docs(ds_copy)[0]
    assert doc["uav"]["renderer"]["dsm"] == "cities/u1bc/dsm.tif"
    sat = cv2.imread(str(ds_copy / doc["image_path"]))
    uvp = cv2.imread(str(ds_copy / doc["uav"]["image_path"]))
    assert psnr(uvp[8:-8, 8:-8], sat[8:-8, 8:-8]) > 30  # both JPEG; nadir over flat ground
    small = tmp_path / "small.tif"
    write_geotiff(small, np.zeros((10, 10), np.float32), replace(georef, width=10, height=10))
    with pytest.raises(Exception, match="10x10 px but city 'u1bc' is 768x768"):
        render_dataset(ds_copy, dsm={"u1bc": small})


def test_render_a_real_image_without_dsm_over_flat_ground(
    small_geotiff: Path, reference_city: Any, tmp_path: Path, psnr: Callable[[Image, Image], float]
) -> None:
    recipe = {
        "name": "files",
        "sampling": {"per_block": 2},
        "uav": {"tilt_deg": [0, 0], "photometric": {"enabled": False},
                "haze": {"enabled": False}, "shadow": {"enabled": False}},
        "cities": [{"id": "g1bc", "image": str(small_geotiff)},
                   {"id": "j1bc", "image": str(reference_city.image)}],
    }  # fmt: skip
    root = tmp_path / "files"
    build(parse_recipe(recipe, tmp_path), root)
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["uav"]["cities"]["g1bc"] == {"rendered": 8, "captured": 0, "dsm": False}
    for doc in sample_docs(root):
        assert doc["uav"]["renderer"]["method"] == "flat_ground"
        sat = cv2.imread(str(root / doc["image_path"]))
        uvp = cv2.imread(str(root / doc["uav"]["image_path"]))
        inner = (slice(16, -16), slice(16, -16))
        if doc["outside_fraction"] == 0:
            assert psnr(uvp[inner], sat[inner]) > 30  # nadir over flat ground (both JPEG)


# ----------------------------------------------------------------------------- poses
def test_export_poses_kml_parses_and_matches_the_json(uav_ds: Path, tmp_path: Path) -> None:
    out = export_poses(uav_ds, tmp_path / "poses.kml", "kml")
    assert out.poses == 16
    tree = ET.parse(out.path)
    root = tree.getroot()
    assert root.tag == f"{{{KML_NS}}}kml"
    ns = {"k": KML_NS}
    placemarks = root.findall(".//k:Placemark", ns)
    assert len(placemarks) == 16
    docs = {d["sample_id"]: d for d in sample_docs(uav_ds)}
    for pm in placemarks:
        sid = pm.findtext("k:name", namespaces=ns)
        assert sid in docs
        cam = pm.find("k:Camera", ns)
        assert cam is not None
        values = {
            key: cam.findtext(f"k:{key}", namespaces=ns)
            for key in ("longitude", "latitude", "altitude", "heading", "tilt", "roll")
        }
        assert cam.findtext("k:altitudeMode", namespaces=ns) == "relativeToGround"
        rec = docs[sid]["uav"]["camera"]
        assert float(values["longitude"] or "nan") == pytest.approx(rec["position_lonlat"][0])
        assert float(values["latitude"] or "nan") == pytest.approx(rec["position_lonlat"][1])
        assert float(values["heading"] or "nan") == pytest.approx(rec["true_heading_deg"])
        assert float(values["tilt"] or "nan") == pytest.approx(rec["tilt_deg"], abs=1e-6)
        assert float(values["altitude"] or "nan") == pytest.approx(
            rec["height_above_ground_m"], abs=1e-4
        )
        assert float(values["roll"] or "nan") == 0.0
    csv = pd.read_csv(export_poses(uav_ds, tmp_path / "p.csv", "csv").path)
    assert tuple(csv.columns) == POSE_COLUMNS and len(csv) == 16
    data = json.loads(export_poses(uav_ds, tmp_path / "p.json", "json").path.read_text())
    assert data["poses"][0]["sample_id"] == csv["sample_id"][0]
    assert data["poses"][0]["heading"] == pytest.approx(csv["heading"][0])
    absolute = pd.read_csv(
        export_poses(uav_ds, tmp_path / "a.csv", "csv", altitude_mode="absolute").path
    )
    assert np.allclose(absolute["altitude"], csv["altitude"] + csv["ground_height_m"])


def test_export_poses_without_views_uses_the_recipe_camera(uav_ds: Path, tmp_path: Path) -> None:
    plain = tmp_path / "plain"
    build(parse_recipe(tiny_recipe(None, per_block=2), tmp_path), plain)
    table = pd.read_csv(export_poses(plain, tmp_path / "p.csv", "csv").path)
    assert (table["camera_source"] == "recipe").all()
    assert table["tilt"].between(0, 30).all()  # the default spec's range


# ----------------------------------------------------------------------------- attach
def test_fit_image() -> None:
    img = np.zeros((300, 400, 3), np.uint8)
    out, box = fit_image(img, 256, "crop")
    assert out.shape == (256, 256, 3) and box == [50, 0, 350, 300]
    assert fit_image(img, 256, "resize")[1] is None
    with pytest.raises(ValueError, match="400x300 px, not 256x256"):
        fit_image(img, 256, "error")


def test_attach_by_sample_id(ds_copy: Path, tmp_path: Path) -> None:
    src = tmp_path / "captures"
    (src / "sub").mkdir(parents=True)
    meta = meta_of(ds_copy)
    ids = list(meta["sample_id"][:3])
    for k, sid in enumerate(ids):
        img = np.full((300, 400, 3), 40 * (k + 1), np.uint8)
        cv2.imwrite(str(src / ("sub" if k else "") / f"{sid}.png"), img)
    (src / f"{meta['sample_id'][3]}.jpg").write_bytes(b"\xff\xd8 not a jpeg")
    cv2.imwrite(str(src / "stray.jpg"), np.zeros((8, 8, 3), np.uint8))
    report = attach_uav(ds_copy, src)
    assert sorted(report.attached) == sorted(ids)
    assert report.unmatched == ["stray.jpg"]
    assert list(report.rejected) == [f"{meta['sample_id'][3]}.jpg"]
    assert report.without_uav == 0  # the others keep their rendered views
    docs = {d["sample_id"]: d for d in sample_docs(ds_copy)}
    uav = docs[ids[1]]["uav"]
    assert uav["source"] == "captured" and uav["capture"]["file"] == f"sub/{ids[1]}.png"
    assert uav["capture"]["crop_box_px"] == [50, 0, 350, 300]
    assert uav["camera"] is not None  # the rendered camera the poses were exported with
    assert not list(Draft202012Validator(load_schema("uav-camera")).iter_errors(uav))
    img = cv2.imread(str(ds_copy / uav["image_path"]))
    assert img.shape == (256, 256, 3) and abs(int(img.mean()) - 80) <= 2
    manifest = json.loads((ds_copy / "manifest.json").read_text())
    assert manifest["uav"]["cities"]["u1bc"]["captured"] == 3
    # the photos' folder relative to the dataset, never this machine's absolute path
    assert manifest["uav"]["attach"]["source"] == Path(os.path.relpath(src, ds_copy)).as_posix()
    assert (
        manifest["files"][uav["image_path"]]["sha256"]
        == hashlib.sha256((ds_copy / uav["image_path"]).read_bytes()).hexdigest()
    )


def test_attach_by_poses(ds_copy: Path, tmp_path: Path) -> None:
    poses = pd.read_csv(export_poses(ds_copy, tmp_path / "p.csv", "csv").path)
    src = tmp_path / "frames"
    src.mkdir()
    rows = poses.iloc[[2, 5, 9]].copy()
    rows["file"] = [f"frame_{k}.jpg" for k in range(3)]
    for name in rows["file"]:
        cv2.imwrite(str(src / name), np.full((256, 256, 3), 99, np.uint8))
    far = rows.iloc[:1].copy()
    far["file"] = "far.jpg"
    far["latitude"] += 0.001  # about 111 m off
    cv2.imwrite(str(src / "far.jpg"), np.zeros((256, 256, 3), np.uint8))
    table = pd.concat([rows, far])[["file", "longitude", "latitude", "heading", "tilt", "altitude"]]
    table.to_csv(src / "poses.csv", index=False)
    report = attach_uav(ds_copy, src, poses=src / "poses.csv", tolerance_m=2.0)
    assert sorted(report.attached) == sorted(poses["sample_id"].iloc[[2, 5, 9]])
    assert report.unmatched == ["far.jpg"]
    docs = {d["sample_id"]: d for d in sample_docs(ds_copy)}
    cap = docs[poses["sample_id"].iloc[5]]["uav"]
    assert cap["capture"]["pose_source"] == "poses"
    assert cap["capture"]["match_distance_m"] < 1.0
    assert cap["camera"]["tilt_deg"] == pytest.approx(poses["tilt"].iloc[5])
    with pytest.raises(DatasetError, match="no UAV image"):
        attach_uav(ds_copy, src, poses=src / "poses.csv", tolerance_m=1e-6)


# ----------------------------------------------------------------------------- export, preview
def test_reference_export_of_the_uav_view(uav_ds: Path, tmp_path: Path) -> None:
    report = export_reference(uav_ds, tmp_path / "ref", paths="relative", view="uav")
    v3d = [s for s in report.sets if s.endswith("_v3d")]
    assert len(v3d) == 1 and any(s.startswith("uav_") for s in report.sets)
    table = pd.read_csv(tmp_path / "ref" / v3d[0] / "metadata" / "metadata.csv")
    assert len(table) == 16
    assert table["target_path"].str.match(r"uav_[0-9a-z]+_u1bc_b\d+_s\d+/patches/").all()
    for col in ("target_path", "p1_path", "p4_path"):
        assert all((tmp_path / "ref" / p).is_file() for p in table[col])
    uav_json = (tmp_path / "ref" / table["target_path"][0]).with_suffix(".json")
    assert "uav" in json.loads(uav_json.read_text())
    plain = export_reference(uav_ds, tmp_path / "ref2")
    assert not any(s.endswith("_v3d") for s in plain.sets)


def test_preview_sheet_shows_the_most_leaning_view(uav_ds: Path, tmp_path: Path) -> None:
    picked = pick_samples(uav_ds, 3)
    assert len(picked) == 3 and picked["sample_id"].is_unique
    out = write_uav_sheet(uav_ds, tmp_path / "sheet.png", 3)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] == 3 * 256 + 2 * 6 and img.shape[1] == 3 * 256 + 12


# ----------------------------------------------------------------------------- CLI
def run(*args: object) -> Any:
    return CliRunner().invoke(app, [str(a) for a in args])


def test_cli_commands_and_outputs(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    build(parse_recipe(tiny_recipe(None, per_block=2), tmp_path), root)
    res = run("render", root, "--view", "uav", "--tilt", "0,20")
    assert res.exit_code == 0, res.output
    meta = meta_of(root)
    assert (meta["uav_path"] != "").all()
    assert all((root / p).is_file() for p in meta["uav_path"])
    res = run("export-poses", root, "--format", "kml", "--out", tmp_path / "p.kml")
    assert res.exit_code == 0, res.output
    assert len(ET.parse(tmp_path / "p.kml").getroot().findall(f".//{{{KML_NS}}}Camera")) == 8
    src = tmp_path / "caps"
    src.mkdir()
    cv2.imwrite(str(src / f"{meta['sample_id'][0]}.jpg"), np.zeros((512, 512, 3), np.uint8))
    res = run("attach-uav", root, "--from", src, "--report", tmp_path / "r.json")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r.json").read_text())["attached"] == 1
    res = run("preview-uav", root, "--out", tmp_path / "s.png", "--n", "2")
    assert res.exit_code == 0, res.output
    assert cv2.imread(str(tmp_path / "s.png")) is not None
    res = run("export-reference", root, "--out", tmp_path / "ref", "--view", "uav")
    assert res.exit_code == 0, res.output
    assert list((tmp_path / "ref").glob("*_v3d/metadata/metadata.csv"))


@pytest.mark.parametrize(
    ("args", "code", "words"),
    [
        (["render", "{root}", "--view", "sat"], 2, "--view 'sat' cannot be rendered"),
        (["render", "{root}", "--tilt", "30,5"], 2, "MIN above MAX"),
        (["render", "{root}", "--dsm", "a.tif", "--dsm", "b.tif"], 2, "does not name its city"),
        (["export-poses", "{root}", "--format", "shp"], 2, "--format 'shp' is unknown"),
        (["attach-uav", "{root}", "--from", "{root}/nowhere"], 2, "is not a folder"),
        (["attach-uav", "{root}", "--from", "{root}/cities"], 1, "no UAV image"),
        (["preview-uav", "{root}", "--out", "x.jpg"], 2, "not a .png path"),
    ],
)
def test_cli_bad_input(uav_ds: Path, args: list[str], code: int, words: str) -> None:
    res = run(*[a.format(root=uav_ds) for a in args])
    assert res.exit_code == code, res.output
    assert words in " ".join(res.output.split())
