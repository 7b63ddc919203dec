"""A city's second epoch (recipe key ``query:``): put onto the city's own grid, stored as
cities/{city}/query.tif, and cut at every pose into query/{city}/{block}/{sample}; compared
with an independent ``rasterio.warp.reproject`` of the query source onto the recorded grid."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import rasterio
import yaml
from affine import Affine
from numpy.typing import NDArray
from pyproj import Transformer
from rasterio.enums import Resampling
from rasterio.warp import reproject

from bearing_data.build import build_recipe_file, sample_dataset
from bearing_data.errors import GeoreferenceError, RecipeError
from bearing_data.schemas import validator
from bearing_data.validation import check_dataset, validate_table

UTM = "EPSG:32654"
X0, Y0 = 385000.0, 3950000.0  # near Tokyo, UTM zone 54N


def texture(n: int, seed: int) -> NDArray[np.uint8]:
    """Smooth random RGB texture (features of a few pixels, like an orthophoto)."""
    rng = np.random.default_rng(seed)
    small = rng.random((n // 3, n // 3, 3)).astype(np.float32) * 255
    return np.asarray(cv2.resize(small, (n, n), interpolation=cv2.INTER_CUBIC).clip(0, 255),
                      np.uint8)  # fmt: skip


def write_tif(path: Path, rgb: NDArray[np.uint8], crs: str, tf: Affine) -> None:
    h, w = rgb.shape[:2]
    with rasterio.open(path, "w", driver="GTiff", width=w, height=h, count=3, dtype="uint8",
                       crs=crs, transform=tf) as ds:  # fmt: skip
        ds.write(np.moveaxis(rgb, -1, 0))


def mercator_query(path: Path, seed: int = 9, n: int = 800) -> None:
    """A 0.6 m EPSG:3857 image (0.49 m on the ground) centred on the UTM city (X0 + 128,
    Y0 - 128), ``n`` px wide: another CRS, another pixel size."""
    to_merc = Transformer.from_crs(UTM, "EPSG:3857", always_xy=True)
    cx, cy = to_merc.transform(X0 + 128, Y0 - 128)
    write_tif(path, texture(n, seed), "EPSG:3857",
              Affine(0.6, 0, cx - n / 2 * 0.6, 0, -0.6, cy + n / 2 * 0.6))  # fmt: skip


def write_inputs(tmp: Path) -> Path:
    """City qa (512 px UTM at 0.5 m, a query in EPSG:3857), city qb (no query); png output."""
    write_tif(tmp / "a.tif", texture(512, 1), UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    write_tif(tmp / "b.tif", texture(512, 2), UTM, Affine(0.5, 0, X0 + 5000, 0, -0.5, Y0))
    mercator_query(tmp / "q.tif")
    recipe = {
        "name": "query",
        "seed": 3,
        "sampling": {"per_block": 2},
        "output": {"image_format": "png"},
        "cities": [
            {"id": "qa", "image": "a.tif", "query": {"image": "q.tif", "resampling": "cubic"}},
            {"id": "qb", "image": "b.tif"},
        ],
    }
    path = tmp / "recipe.yaml"
    path.write_text(yaml.safe_dump(recipe))
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("query")
    build_recipe_file(write_inputs(tmp), tmp / "ds")
    return tmp / "ds"


def reprojected(src_path: Path, record: dict[str, object]) -> NDArray[np.uint8]:
    """The query source reprojected by rasterio onto the city grid the record states (with
    the resampling it records)."""
    geo, query = record["georeference"], record["query"]
    assert isinstance(geo, dict) and isinstance(query, dict)
    c, a, b, f, d, e = geo["geotransform"]
    out = np.zeros((3, geo["height"], geo["width"]), np.uint8)
    with rasterio.open(src_path) as src:
        reproject(src.read(), out, src_transform=src.transform, src_crs=src.crs,
                  dst_transform=Affine(a, b, c, d, e, f), dst_crs=geo["crs_wkt"],
                  resampling=Resampling[query["resampling"]])  # fmt: skip
    return np.moveaxis(out, 0, -1)


def patch_by_hand(img: NDArray[np.uint8], u: float, v: float, h: float, n: int) -> NDArray:
    """The n x n patch at (u, v) whose up is the heading, by bilinear remap (independent of
    the toolkit's warp): patch pixel (i, j) sits at (u, v) + dx * right + dy * down."""
    dx, dy = np.meshgrid(np.arange(n) + 0.5 - n / 2, np.arange(n) + 0.5 - n / 2)
    r = np.radians(h)
    x = u + dx * np.cos(r) - dy * np.sin(r)
    y = v + dx * np.sin(r) + dy * np.cos(r)
    mx, my = (x - 0.5).astype(np.float32), (y - 0.5).astype(np.float32)
    return np.asarray(cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))


def read_rgb(path: Path) -> NDArray[np.uint8]:
    with rasterio.open(path) as ds:
        return np.moveaxis(ds.read([1, 2, 3]), 0, -1)


def test_query_is_the_reprojected_source_on_the_city_grid(built: Path) -> None:
    record = json.loads((built / "cities/qa/city.json").read_text())
    assert list(validator("city").iter_errors(record)) == []
    q = record["query"]
    assert q["image"] == "cities/qa/query.tif" and q["kind"] == "file"
    assert q["sources"][0]["path"] == "q.tif" and q["sources"][0]["name"] == "q.tif"
    assert q["resampling"] == "cubic" and q["bands"] == [1, 2, 3] and q["nodata_fraction"] == 0
    with rasterio.open(built / "cities/qa/rsi.tif") as a, rasterio.open(built / q["image"]) as b:
        assert (a.crs, a.transform, a.shape) == (b.crs, b.transform, b.shape)
    stored = read_rgb(built / q["image"]).astype(int)
    ref = reprojected(built.parent / "q.tif", record)
    assert np.abs(stored - ref).mean() <= 2.0
    assert np.abs(stored - read_rgb(built / "cities/qa/rsi.tif")).mean() > 20  # not the image


def test_query_patches_are_cut_at_the_pose_and_tiles_from_the_image(built: Path) -> None:
    meta = pd.read_csv(built / "metadata.csv", keep_default_na=False)
    assert validate_table("metadata", meta) == []
    record = json.loads((built / "cities/qa/city.json").read_text())
    ref = reprojected(built.parent / "q.tif", record)
    qa = meta[meta["city_id"] == "qa"]
    assert len(qa) == 2 and (qa["query_path"].str.startswith("query/qa/")).all()
    for row in qa.itertuples():
        got = cv2.cvtColor(cv2.imread(str(built / row.query_path)), cv2.COLOR_BGR2RGB)
        want = patch_by_hand(ref, row.u, row.v, row.heading_deg, 256)
        assert np.abs(got.astype(int) - want).mean() <= 2.0
        doc = json.loads((built / row.json_path).read_text())
        assert doc["query_path"] == row.query_path
        assert list(validator("sample").iter_errors(doc)) == []
    image = read_rgb(built / "cities/qa/rsi.tif")
    tile = cv2.cvtColor(cv2.imread(str(built / "tiles/qa/qa_r00_c01.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(tile, image[0:256, 256:512])  # tiles always come from the image


def test_a_city_without_query_keeps_todays_records(built: Path) -> None:
    meta = pd.read_csv(built / "metadata.csv", keep_default_na=False)
    qb = meta[meta["city_id"] == "qb"]
    assert len(qb) == 2 and (qb["query_path"] == "").all()
    doc = json.loads((built / qb["json_path"].iloc[0]).read_text())
    assert "query_path" not in doc
    assert "query" not in json.loads((built / "cities/qb/city.json").read_text())
    assert not (built / "query/qb").exists() and not (built / "cities/qb/query.tif").exists()
    report = check_dataset(built, deep=True)
    assert report.ok, report.findings


def test_resampling_reads_the_query_again(built: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(built, root)
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["recipe"]["cities"][0]["query"] == {"image": "q.tif", "resampling": "cubic"}
    sample_dataset(root, per_block=3, cities=["qa"])
    meta = pd.read_csv(root / "metadata.csv", keep_default_na=False)
    qa = meta[meta["city_id"] == "qa"]
    assert len(qa) == 3 and all((root / p).is_file() for p in qa["query_path"])
    assert (meta[meta["city_id"] == "qb"]["query_path"] == "").all()
    assert check_dataset(root).ok


def test_native_grid_city_gets_its_query_on_its_own_grid(tmp_path: Path) -> None:
    """A city read as it is (no aoi/gsd): the query is warped onto its native grid."""
    big = texture(600, 4)
    write_tif(tmp_path / "a.tif", big[40:552, 40:552], UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    # the same ground 1 m east, at 0.4 m per pixel: another pixel lattice
    write_tif(tmp_path / "q.tif", texture(700, 5), UTM, Affine(0.4, 0, X0 - 20, 0, -0.4, Y0 + 20))
    city = {"id": "na", "image": "a.tif", "query": {"image": ["q.tif"]}}
    recipe = {"name": "native", "sampling": {"per_block": 1}, "cities": [city]}
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(recipe))
    build_recipe_file(tmp_path / "r.yaml", tmp_path / "ds")
    record = json.loads((tmp_path / "ds/cities/na/city.json").read_text())
    assert "target" not in record and record["width"] == 512
    assert record["query"]["resampling"] == "average"  # 0.4 m onto 0.5 m: downsampling
    stored = read_rgb(tmp_path / "ds/cities/na/query.tif").astype(int)
    assert np.abs(stored - reprojected(tmp_path / "q.tif", record)).mean() <= 2.0


def test_a_query_that_does_not_cover_the_city_is_refused(tmp_path: Path) -> None:
    write_tif(tmp_path / "a.tif", texture(512, 1), UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    # half the city: the query ends 128 m east of the city's west edge
    write_tif(tmp_path / "q.tif", texture(256, 2), UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    recipe = {"name": "bad", "cities": [{"id": "qa", "image": "a.tif",
                                         "query": {"image": "q.tif"}}]}  # fmt: skip
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(recipe))
    with pytest.raises(GeoreferenceError, match=r"does not cover the city: 75\.0% of it"):
        build_recipe_file(tmp_path / "r.yaml", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    recipe["cities"][0]["query"] = {"image": "q.tif"}
    recipe["cities"][0].pop("image")
    recipe["cities"][0]["synthetic"] = {"size": 512}
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(recipe))
    with pytest.raises(RecipeError, match="'query' needs an image"):
        build_recipe_file(tmp_path / "r.yaml", tmp_path / "out")
