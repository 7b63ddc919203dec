"""croissant: the document validates with mlcroissant and every record set loads, with values,
types, hashes and extents checked against independent reads (pandas, hashlib, PIL, rasterio +
pyproj)."""

from __future__ import annotations

import builtins
import hashlib
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import mlcroissant as mlc
import numpy as np
import pandas as pd
import pytest
import rasterio
from PIL import Image
from pyproj import Transformer

from bearing_data import layout
from bearing_data.errors import DatasetError, MissingDependencyError
from bearing_data.metadata import CITATION, write_croissant
from bearing_data.schemas import load_schema

CROISSANT_TYPES = {"integer": "sc:Integer", "number": "sc:Float", "string": "sc:Text"}


@pytest.fixture(scope="module")
def doc(meta_ds: Path) -> dict[str, Any]:
    report = write_croissant(meta_ds, license="cc-by-4.0")
    assert report.path == meta_ds / layout.CROISSANT
    data: dict[str, Any] = json.loads(report.path.read_text())
    return data


@pytest.fixture(scope="module")
def records(meta_ds: Path, doc: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    ds = mlc.Dataset(jsonld=str(meta_ds / layout.CROISSANT))  # raises on any error
    assert not ds.metadata.issues.errors
    return {rs["name"]: list(ds.records(record_set=rs["name"])) for rs in doc["recordSet"]}


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _meta(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)


def test_record_sets_and_counts(meta_ds: Path, records: dict[str, list[dict[str, Any]]]) -> None:
    meta = _meta(meta_ds)
    tiles = pd.read_csv(meta_ds / layout.TILES_TABLE, dtype=str)
    assert list(records) == [
        "splits",
        "cities",
        "samples",
        "satellite-view-files",
        "satellite-view",
        "query-view-files",
        "query-view",
        "uav-view-files",
        "uav-view",
        "tiles-files",
        "tiles",
    ]
    assert len(records["samples"]) == len(records["satellite-view"]) == len(meta)
    assert len(records["uav-view"]) == (meta["uav_path"] != "").sum() > 0
    assert len(records["query-view"]) == (meta["query_path"] != "").sum() > 0
    assert len(records["tiles"]) == len(tiles)
    assert sorted(_text(r["cities/city_id"]) for r in records["cities"]) == ["m1bc", "m2bc"]
    names = {_text(r["splits/name"]): _text(r["splits/url"]) for r in records["splits"]}
    assert names == {
        "train": "cr:TrainingSplit",
        "val": "cr:ValidationSplit",
        "test": "cr:TestSplit",
    }


@pytest.mark.parametrize(
    ("view", "column"),
    [("satellite-view", "sat_path"), ("uav-view", "uav_path"), ("query-view", "query_path")],
)
def test_view_rows_match_metadata(
    meta_ds: Path, records: dict[str, list[dict[str, Any]]], view: str, column: str
) -> None:
    meta = _meta(meta_ds).set_index("sample_id")
    for rec in records[view]:
        row = meta.loc[_text(rec[f"{view}/sample_id"])]
        assert _text(rec[f"{view}/{column}"]) == row[column]
        assert rec[f"{view}/lon"] == float(row["lon"])
        assert rec[f"{view}/block_x"] == int(row["block_x"])
        assert _text(rec[f"{view}/split"]) == row["split"]
        with Image.open(meta_ds / row[column]) as img:
            expected = np.asarray(img.convert("RGB"))
        assert np.array_equal(np.asarray(rec[f"{view}/image"].convert("RGB")), expected)


def test_every_column_is_a_typed_field(meta_ds: Path, doc: dict[str, Any]) -> None:
    props = load_schema("metadata")["properties"]
    sets = {rs["name"]: {f["name"]: f for f in rs["field"]} for rs in doc["recordSet"]}
    for view in ("samples", "satellite-view", "uav-view", "query-view"):
        fields = sets[view]
        for col in _meta(meta_ds).columns:
            t = props.get(col, {"type": "string"})["type"]  # query_path: not in the schema yet
            t = next(x for x in t if x != "null") if isinstance(t, list) else t
            assert fields[col]["dataType"] == CROISSANT_TYPES[t], (view, col)
    assert sets["satellite-view"]["image"]["dataType"] == "sc:ImageObject"
    assert sets["tiles"]["row"]["dataType"] == "sc:Integer"
    assert sets["tiles"]["center_lon"]["dataType"] == "sc:Float"


def test_files_have_their_sha256(meta_ds: Path, doc: dict[str, Any]) -> None:
    objects = {d["contentUrl"]: d for d in doc["distribution"] if d["@type"] == "cr:FileObject"}
    expected = {layout.MANIFEST, layout.METADATA, layout.TILES_TABLE, layout.BLOCKS_TABLE}
    for city in ("m1bc", "m2bc"):
        expected |= {
            layout.city_image(city),
            layout.city_dsm(city),
            layout.city_record(city),
            layout.city_sidecar(city),
        }
    assert set(objects) == expected
    for rel, obj in objects.items():
        assert obj["sha256"] == hashlib.sha256((meta_ds / rel).read_bytes()).hexdigest()
    sets = {d["name"]: d["includes"] for d in doc["distribution"] if d["@type"] == "cr:FileSet"}
    assert sets["uav-view-images"] == "uav/**/*.jpg"  # one glob: written unboxed
    assert sets["query-view-images"] == "query/**/*.jpg"


def test_licence_citation_and_rai(doc: dict[str, Any]) -> None:
    assert doc["license"] == "cc-by-4.0"
    assert doc["citeAs"] == CITATION and "Beyond Matching to Tiles" in CITATION
    assert doc["conformsTo"] == "http://mlcommons.org/croissant/1.1"
    for key in (
        "rai:dataCollection",
        "rai:dataBiases",
        "rai:personalSensitiveInformation",
        "rai:dataUseCases",
        "rai:dataLimitations",
        "rai:dataSocialImpact",
        "rai:dataAnnotationProtocol",
        "rai:dataReleaseMaintenancePlan",
    ):
        assert isinstance(doc[key], str) and doc[key], key
    assert "m1bc: synthetic image" in doc["rai:dataCollection"]


def test_spatial_coverage_matches_pyproj(meta_ds: Path, doc: dict[str, Any]) -> None:
    places = {p["name"]: p for p in doc["spatialCoverage"]}
    for city in ("m1bc", "m2bc"):
        with rasterio.open(meta_ds / layout.city_image(city)) as src:
            t, crs, w, h = src.transform, src.crs, src.width, src.height
        to_wgs = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        corners = [t @ (x, y) for x, y in ((0, 0), (w, 0), (w, h), (0, h))]
        lon, lat = to_wgs.transform(*zip(*corners, strict=True))
        south, west, north, east = map(float, places[city]["geo"]["box"].split())
        assert west == pytest.approx(min(lon), abs=1e-9)
        assert east == pytest.approx(max(lon), abs=1e-9)
        assert south == pytest.approx(min(lat), abs=1e-9)
        assert north == pytest.approx(max(lat), abs=1e-9)
        crs_value = places[city]["additionalProperty"][0]
        assert crs_value == {
            "@type": "sc:PropertyValue",
            "name": "crs",
            "value": f"EPSG:{crs.to_epsg()}",
        }


def test_same_bytes_twice_and_out_elsewhere(meta_ds: Path, tmp_path: Path) -> None:
    write_croissant(meta_ds, tmp_path / "a.json", license="cc-by-4.0")
    report = write_croissant(meta_ds, tmp_path / "c.json", license="cc-by-4.0")
    assert report.notes and "relative to the dataset root" in report.notes[0]
    assert (tmp_path / "c.json").read_bytes() == (tmp_path / "a.json").read_bytes()


def test_missing_mlcroissant_names_the_extra(
    meta_ds: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = builtins.__import__

    def fake(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("mlcroissant"):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    monkeypatch.delitem(sys.modules, "mlcroissant")
    with pytest.raises(MissingDependencyError, match=r"bearing-data\[metadata\]"):
        write_croissant(meta_ds, tmp_path / "c.json")
    assert not (tmp_path / "c.json").exists()


def test_link_out_of_the_dataset_is_refused(meta_ds: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(meta_ds, root, symlinks=True)
    (root / layout.CROISSANT).unlink(missing_ok=True)
    outside = tmp_path / "secret.jpg"
    outside.write_bytes(b"\xff\xd8secret")
    tile = root / pd.read_csv(root / layout.TILES_TABLE, dtype=str)["path"][0]
    tile.unlink()
    tile.symlink_to(outside)
    with pytest.raises(DatasetError, match="resolves outside the dataset root"):
        write_croissant(root)
    assert not (root / layout.CROISSANT).exists()
