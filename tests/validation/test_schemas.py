"""The shipped JSON Schemas against what the builder writes, and bearing_data.validation.

A tiny dataset (a 768x768 GeoTIFF in EPSG:32654: 3x3 tiles, 2x2 blocks) is built once through the
library; every document and table it holds must validate, and broken copies must be rejected with
a message naming the offending field.
"""

from __future__ import annotations

import copy
import json
import random
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pytest
import rasterio
from affine import Affine
from jsonschema import Draft202012Validator

from bearing_data import layout
from bearing_data.build import sample_dataset, tile_into
from bearing_data.export import export_reference
from bearing_data.metadata import METADATA_COLUMNS, REFERENCE_COLUMNS, read_table
from bearing_data.recipes import parse_recipe
from bearing_data.reference import SIDECAR_FIELDS
from bearing_data.schemas import load_schema, schema_dir
from bearing_data.validation import (
    _draft7,
    _fast_reject,
    validate_csv,
    validate_dataset,
    validate_json,
    validate_sample_jsons,
    validate_table,
)

CITY = "01bc"
PER_BLOCK = 6
SCHEMAS = [
    "sample", "metadata", "tiles", "blocks", "city", "manifest", "reference-metadata", "sidecar",
]  # fmt: skip
TABLES = {"metadata": METADATA_COLUMNS, "reference-metadata": REFERENCE_COLUMNS}


# ----------------------------------------------------------------------------- fixtures


def _write_city_tif(path: Path, seed: int = 0) -> None:
    """A 768x768 3-band uint8 GeoTIFF (UTM 54N, 0.25 m/px) with a random smooth texture."""
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0, 255, (24, 24, 3)).astype(np.float32)
    smooth = cv2.resize(coarse, (768, 768), interpolation=cv2.INTER_CUBIC)
    detail = cv2.GaussianBlur(rng.normal(0, 12, (768, 768, 3)).astype(np.float32), (0, 0), 2.0)
    img = np.clip(smooth + detail, 0, 255).astype(np.uint8).transpose(2, 0, 1)
    with rasterio.open(
        path, "w", driver="GTiff", width=768, height=768, count=3, dtype="uint8",
        crs="EPSG:32654", transform=Affine(0.25, 0.0, 384000.0, 0.0, -0.25, 3950000.0),
    ) as ds:  # fmt: skip
        ds.write(img)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("schemas")
    tif = base / "city.tif"
    _write_city_tif(tif)
    root = base / "ds"
    recipe = parse_recipe(
        {"name": "schema-test", "cities": [{"id": CITY, "image": str(tif)}]}, base, source="test"
    )
    tile_into(recipe, root)
    sample_dataset(root, per_block=PER_BLOCK)
    return root


@pytest.fixture(scope="module")
def export(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export") / "ref"
    export_reference(dataset, out, paths="relative")
    return out


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _sample_paths(root: Path) -> list[str]:
    return list(read_table(root / layout.METADATA)["json_path"])


@pytest.fixture
def sample_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / _sample_paths(dataset)[0])
    return doc


@pytest.fixture
def city_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.city_record(CITY))
    return doc


@pytest.fixture
def sidecar_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.city_sidecar(CITY))
    return doc


@pytest.fixture
def manifest_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.MANIFEST)
    return doc


# ----------------------------------------------------------------------------- the schemas


@pytest.mark.parametrize("name", SCHEMAS)
def test_schema_is_well_formed(name: str) -> None:
    schema = load_schema(name)
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"].endswith(f"/{name}.schema.json")
    assert schema["title"] and schema["description"]
    assert (schema_dir() / f"{name}.schema.json").is_file()


def _properties(schema: Any, where: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(schema, dict):
        for key, sub in schema.get("properties", {}).items():
            yield f"{where}.{key}", sub
        for key, sub in schema.items():
            if key != "properties":
                yield from _properties(sub, f"{where}/{key}")
        for key, sub in schema.get("properties", {}).items():
            yield from _properties(sub, f"{where}.{key}")
    elif isinstance(schema, list):
        for i, sub in enumerate(schema):
            yield from _properties(sub, f"{where}[{i}]")


@pytest.mark.parametrize("name", SCHEMAS)
def test_every_property_is_described(name: str) -> None:
    missing = [w for w, sub in _properties(load_schema(name)) if not sub.get("description")]
    assert not missing, f"properties without a description: {missing}"


@pytest.mark.parametrize("name", ["sample", "city", "sidecar"])
def test_documents_are_closed(name: str) -> None:
    assert load_schema(name)["additionalProperties"] is False


@pytest.mark.parametrize("name", ["metadata", "tiles", "blocks", "reference-metadata"])
def test_row_schemas_list_their_columns(name: str) -> None:
    schema = load_schema(name)
    assert schema["x-columns"] == schema["required"]
    assert set(schema["x-columns"]) | set(schema.get("x-optional-columns", [])) == set(
        schema["properties"]
    )
    if name in TABLES:
        assert tuple(schema["x-columns"]) == TABLES[name]


def test_sidecar_schema_matches_the_writer() -> None:
    assert tuple(load_schema("sidecar")["required"]) == SIDECAR_FIELDS


# ----------------------------------------------------------------------------- valid dataset


def test_every_sample_json_validates(dataset: Path) -> None:
    paths = _sample_paths(dataset)
    assert len(paths) == 4 * PER_BLOCK
    assert validate_sample_jsons(dataset, paths) == []
    for rel in paths:  # the slow, explaining path agrees
        assert validate_json("sample", _json(dataset / rel)) == [], rel


def test_city_record_sidecar_and_manifest_validate(
    city_doc: dict[str, Any], sidecar_doc: dict[str, Any], manifest_doc: dict[str, Any]
) -> None:
    assert validate_json("city", city_doc) == []
    assert validate_json("sidecar", sidecar_doc) == []
    assert validate_json("manifest", manifest_doc) == []


@pytest.mark.parametrize(
    ("name", "table"),
    [("metadata", layout.METADATA), ("tiles", layout.TILES_TABLE), ("blocks", layout.BLOCKS_TABLE)],
)
def test_tables_validate(dataset: Path, name: str, table: str) -> None:
    assert validate_csv(name, dataset / table) == []
    df = read_table(dataset / table)  # as the library itself reads it
    assert len(df) > 0
    assert validate_table(name, df) == []


def test_whole_dataset_validates(dataset: Path) -> None:
    done: list[int] = []
    assert validate_dataset(dataset, progress=done.append) == []
    assert sum(done) == 4 * PER_BLOCK


def test_reference_layout_and_synthetic_cities_validate(
    reference_city: Any, tmp_path: Path
) -> None:
    """A JPEG + sidecar city (EPSG:4326) and a synthetic city with a DSM, in one dataset."""
    assert validate_json("sidecar", reference_city.sidecar) == []
    root = tmp_path / "ds"
    cities = [
        {"id": "34bc", "image": str(reference_city.image)},
        {"id": "syn", "synthetic": {"size": 512, "seed": 3}},
    ]
    recipe = parse_recipe({"name": "mixed", "cities": cities}, tmp_path, source="test")
    tile_into(recipe, root)
    sample_dataset(root, per_block=2)
    assert validate_dataset(root) == []
    record = _json(root / layout.city_record("syn"))
    assert record["source"]["kind"] == "synthetic"
    assert record["dsm"] == layout.city_dsm("syn")


def test_reference_export_validates(export: Path) -> None:
    tables = sorted(export.glob("*/metadata/metadata.csv"))
    assert tables
    for path in tables:
        assert validate_csv("reference-metadata", path) == [], path


def test_reference_export_with_optional_columns(export: Path) -> None:
    df = pd.read_csv(next(export.glob("*/metadata/metadata.csv")))
    df["alt"] = 204.5
    df["fov"] = 17.8
    assert validate_table("reference-metadata", df) == []


# ----------------------------------------------------------------------------- broken documents

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    def apply(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = doc
        for p in parents:
            node = node[p]
        node[last] = value

    return apply


def _delete(path: str) -> Mutation:
    def apply(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = doc
        for p in parents:
            node = node[p]
        del node[last]

    return apply


SAMPLE_BREAKS: list[tuple[str, Mutation, str]] = [
    ("heading 400", _set("heading_deg", 400.0), "heading_deg"),
    ("heading 360", _set("heading_deg", 360.0), "heading_deg"),
    ("negative true heading", _set("true_heading_deg", -1.0), "true_heading_deg"),
    ("missing heading", _delete("heading_deg"), "heading_deg"),
    ("missing camera tilt", _delete("camera.tilt_deg"), "tilt_deg"),
    ("extra field", _set("weather", "fog"), "weather"),
    ("extra label", _set("labels.z_norm", 0.0), "z_norm"),
    ("footprint of 3", lambda d: d["footprint_px"].pop(), "footprint_px"),
    ("footprint of 5", lambda d: d["footprint_lonlat"].append([139.7, 35.6]), "footprint_lonlat"),
    ("footprint corner of 3", lambda d: d["footprint_px"][0].append(0.0), "footprint_px[0]"),
    ("iou 1.5", _set("iou.p2", 1.5), "iou.p2"),
    ("x_norm 1.5", _set("labels.x_norm", 1.5), "labels.x_norm"),
    ("lon 200", lambda d: d["center_lonlat"].__setitem__(0, 200.0), "center_lonlat[0]"),
    ("lat -91", lambda d: d["footprint_lonlat"][2].__setitem__(1, -91.0), "footprint_lonlat[2]"),
    ("bad sample id", _set("sample_id", "01bc_b0_00_s001"), "sample_id"),
    ("bad city id", _set("city_id", "tokyo"), "city_id"),
    ("string heading", _set("heading_deg", "90"), "heading_deg"),
    ("boolean draws", _set("draws", True), "draws"),
    ("float block index", _set("block_x", 0.5), "block_x"),
    ("NaN nodata", _set("nodata_fraction", float("nan")), "nodata_fraction"),
    ("unknown view", _set("view", "street"), "view"),
    ("absolute tile path", _set("tiles.p1", "/data/tiles/01bc/01bc_r00_c00.jpg"), "tiles.p1"),
    ("fov 180", _set("camera.fov_deg", 180.0), "fov_deg"),
]


@pytest.mark.parametrize(
    ("case", "mutate", "field"), SAMPLE_BREAKS, ids=[c[0] for c in SAMPLE_BREAKS]
)
def test_sample_schema_rejects(
    sample_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(sample_doc)
    errors = validate_json("sample", sample_doc)
    assert errors, case
    assert any(field in e for e in errors), errors
    assert all("\n" not in e for e in errors)
    assert _fast_reject("sample")(sample_doc) is not None


def test_broken_sample_files_are_reported_by_path(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(dataset / "sat", root / "sat")
    paths = _sample_paths(dataset)
    bad = json.loads((root / paths[1]).read_text())
    bad["heading_deg"] = 400.0
    (root / paths[1]).write_text(json.dumps(bad))
    (root / paths[2]).write_text("{not json")
    (root / paths[3]).unlink()
    moved = json.loads((root / paths[4]).read_text())
    moved["labels"]["y_uccs"] = moved["labels"]["y_norm"]  # schema-valid, but inconsistent
    (root / paths[4]).write_text(json.dumps(moved))
    errors = validate_sample_jsons(root, paths)
    assert len(errors) == 4, errors
    assert errors[0].startswith(f"{paths[1]}: heading_deg")
    assert errors[1].startswith(f"{paths[2]}: not valid JSON")
    assert errors[2].startswith(f"{paths[3]}: cannot be read")
    assert errors[3].startswith(f"{paths[4]}: labels.x_uccs/y_uccs")
    assert validate_sample_jsons(root, paths, max_errors=2)[-1] == "stopped after 2 errors"


def test_sample_name_must_match_its_file(dataset: Path, tmp_path: Path) -> None:
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    other = rel.replace("_s000.json", "_s999.json")
    (tmp_path / other).parent.mkdir(parents=True)
    (tmp_path / other).write_text(json.dumps(doc))
    errors = validate_sample_jsons(tmp_path, [other])
    assert any("does not match the file name" in e for e in errors), errors


CITY_BREAKS: list[tuple[str, Mutation, str]] = [
    ("extra field", _set("owner", "me"), "owner"),
    ("missing grid", _delete("grid"), "grid"),
    ("missing tile size", _delete("grid.tile_size"), "tile_size"),
    ("extra grid key", _set("grid.overlap", 0), "overlap"),
    ("bad sha256", _set("source.sha256", "abc"), "source.sha256"),
    ("unknown source kind", _set("source.kind", "wms"), "source.kind"),
    (
        "synthetic without seed",
        _set(
            "source",
            {"kind": "synthetic", "size": 512, "gsd": 0.25, "center_lonlat": [139.7, 35.7]},
        ),
        "seed",
    ),
    ("geotransform of 5", lambda d: d["georeference"]["geotransform"].pop(), "geotransform"),
    ("dsm elsewhere", _set("dsm", "dsm.tif"), "dsm"),
    ("negative gsd", _set("gsd_m", -0.25), "gsd_m"),
    ("lat 95", lambda d: d["center_lonlat"].__setitem__(1, 95.0), "center_lonlat[1]"),
]


@pytest.mark.parametrize(("case", "mutate", "field"), CITY_BREAKS, ids=[c[0] for c in CITY_BREAKS])
def test_city_schema_rejects(
    city_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(city_doc)
    errors = validate_json("city", city_doc)
    assert any(field in e for e in errors), errors
    assert _fast_reject("city")(city_doc) is not None


def test_city_schema_accepts_a_synthetic_source(city_doc: dict[str, Any]) -> None:
    city_doc["source"] = {
        "kind": "synthetic", "seed": 3, "size": 768, "gsd": 0.25, "center_lonlat": [139.7, 35.7],
    }  # fmt: skip
    assert validate_json("city", city_doc) == []


SIDECAR_BREAKS: list[tuple[str, Mutation, str]] = [
    ("missing lat_per_pixel", _delete("lat_per_pixel"), "lat_per_pixel"),
    ("extra field", _set("zoom", 18), "zoom"),
    ("coorsys 3857", _set("coorsys", 3857), "coorsys"),
    ("dashed date", _set("time", "2024-05-01"), "time"),
    ("mid of 3", lambda d: d["left_mid"].append(0.0), "left_mid"),
    ("lng 181", _set("lng", 181.0), "lng"),
    ("zero pixel size", _set("lng_per_pixel", 0.0), "lng_per_pixel"),
    ("float width", _set("width_pixel", 768.5), "width_pixel"),
]


@pytest.mark.parametrize(
    ("case", "mutate", "field"), SIDECAR_BREAKS, ids=[c[0] for c in SIDECAR_BREAKS]
)
def test_sidecar_schema_rejects(
    sidecar_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(sidecar_doc)
    errors = validate_json("sidecar", sidecar_doc)
    assert any(field in e for e in errors), errors
    assert _fast_reject("sidecar")(sidecar_doc) is not None


MANIFEST_BREAKS: list[tuple[str, Mutation, str]] = [
    ("missing files", _delete("files"), "files"),
    ("wrong format", _set("format", "other"), "format"),
    ("bad hash", lambda d: next(iter(d["files"].values())).__setitem__("sha256", "x"), "sha256"),
    (
        "absolute file",
        lambda d: d["files"].__setitem__("/etc/passwd", {"size": 1, "sha256": "0" * 64}),
        "files",
    ),
    (
        "slot order",
        _set("conventions.p_slot_order", ["top-left", "bottom-left", "top-right", "bottom-right"]),
        "p_slot_order",
    ),
    ("recipe unknown key", _set("recipe.grid.overlap", 1), "recipe"),
    ("negative count", _set("counts.metadata", -1), "counts.metadata"),
    (
        "bad city key",
        lambda d: d["cities"].__setitem__("tokyo", {"width": 768, "height": 768}),
        "cities",
    ),
]


@pytest.mark.parametrize(
    ("case", "mutate", "field"), MANIFEST_BREAKS, ids=[c[0] for c in MANIFEST_BREAKS]
)
def test_manifest_schema_rejects(
    manifest_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(manifest_doc)
    errors = validate_json("manifest", manifest_doc)
    assert any(field in e for e in errors), errors


def test_recipe_errors_inside_the_manifest_name_their_path(manifest_doc: dict[str, Any]) -> None:
    manifest_doc["recipe"]["grid"]["tile_size"] = 8
    assert validate_json("manifest", manifest_doc) == [
        "recipe.grid.tile_size: 8 is less than the minimum of 16"
    ]


# ----------------------------------------------------------------------------- broken tables


def _metadata(dataset: Path) -> pd.DataFrame:
    return read_table(dataset / layout.METADATA)


def test_table_missing_column(dataset: Path) -> None:
    errors = validate_table("metadata", _metadata(dataset).drop(columns=["iou_p3"]))
    assert errors == ["missing column(s) iou_p3"]


def test_csv_missing_column(dataset: Path, tmp_path: Path) -> None:
    path = tmp_path / "tiles.csv"
    read_table(dataset / layout.TILES_TABLE).drop(columns=["path"]).to_csv(path, index=False)
    assert validate_csv("tiles", path) == ["missing column(s) path"]


def test_table_extra_and_reordered_columns(dataset: Path) -> None:
    df = _metadata(dataset)
    df["colour"] = "red"
    cols = list(df.columns)
    cols[0], cols[1] = cols[1], cols[0]
    errors = validate_table("metadata", df[cols])
    assert any("unknown column(s) colour" in e for e in errors), errors
    assert any(e.startswith("columns out of order") and "city_id, sample_id" in e for e in errors)


def _with_optional_columns(df: pd.DataFrame) -> pd.DataFrame:
    """metadata rows with every optional column the later steps add, in a shuffled order."""
    n = len(df)
    df = df.copy()
    df["flag"] = ["", "low_texture", "low_texture;nodata", *[""] * (n - 3)]
    df["split"] = (["train", "val", "test", "excluded"] * n)[:n]
    df["texture"] = 4.5
    df["weather"] = (["none", "fog", "rain", "snow", "illumination"] * n)[:n]
    df["weather_params"] = ["", '{"fog":{"alpha":0.3}}', *[""] * (n - 2)]
    df["weather_path"] = ["", df["sat_path"][1].replace(".jpg", ".fog.jpg"), *[""] * (n - 2)]
    df["uav_path"] = ""
    df["dup_group"] = -1
    return df


def test_optional_columns_validate_in_any_order_after_the_core(
    dataset: Path, tmp_path: Path
) -> None:
    df = _with_optional_columns(_metadata(dataset))
    assert validate_table("metadata", df) == []
    path = tmp_path / "metadata.csv"
    df.to_csv(path, index=False)  # empty strings become empty cells
    assert validate_csv("metadata", path) == []
    cols = list(df.columns)
    cols.insert(3, cols.pop(cols.index("texture")))
    errors = validate_table("metadata", df[cols])
    expected = "columns out of order: optional column(s) texture before the core columns"
    assert errors == [expected], errors


@pytest.mark.parametrize(
    ("column", "value", "words"),
    [
        ("split", "holdout", "is not one of"),
        ("weather", "hail", "is not one of"),
        ("weather_params", "{not json", "is not JSON text"),
        ("weather_path", "../fog.jpg", "does not match"),
        ("uav_path", "/abs/uav.jpg", "does not match"),
        ("texture", -1.0, "less than the minimum of 0"),
        ("dup_group", 1.5, "is not of type 'integer'"),
        ("flag", "Low Texture", "does not match"),
    ],
)
def test_optional_columns_reject_bad_cells(
    dataset: Path, column: str, value: Any, words: str
) -> None:
    df = _with_optional_columns(_metadata(dataset))
    df[column] = df[column].astype(object)
    df.loc[2, column] = value
    errors = validate_table("metadata", df)
    assert len(errors) == 1 and errors[0].startswith(f"row 2: {column}: "), errors
    assert words in errors[0], errors


def test_table_row_with_iou_above_one(dataset: Path) -> None:
    df = _metadata(dataset)
    df.loc[3, "iou_p2"] = 1.5
    df.loc[7, "iou_p2"] = 2.0
    assert validate_table("metadata", df) == [
        "row 3: iou_p2: 1.5 is greater than the maximum of 1 (and 1 more rows)"
    ]


@pytest.mark.parametrize(
    ("column", "value", "words"),
    [
        ("heading_deg", 360.0, "greater than or equal to the maximum of 360"),
        ("x_norm", -1.01, "less than the minimum of -1"),
        ("lat", 91.0, "greater than the maximum of 90"),
        ("block_x", 1.5, "is not of type 'integer'"),
        ("u", "left", "is not of type 'number'"),
        ("gsd_m", float("inf"), "is not a finite number"),
        ("theta", None, "is missing"),
        ("sample_id", "01bc-b00-00-s000", "does not match"),
        ("p1_path", "tiles\\01bc\\01bc_r00_c00.jpg", "does not match"),
        ("json_path", "../outside.json", "does not match"),
        ("patch_size", 8, "less than the minimum of 16"),
    ],
)
def test_table_rejects_bad_cells(dataset: Path, column: str, value: Any, words: str) -> None:
    df = _metadata(dataset)
    df[column] = df[column].astype(object)
    df.loc[2, column] = value
    errors = validate_table("metadata", df)
    assert len(errors) == 1, errors
    assert errors[0].startswith(f"row 2: {column}: ") and words in errors[0], errors


def test_table_rejects_duplicate_ids(dataset: Path) -> None:
    df = _metadata(dataset)
    sid = str(df["sample_id"].iloc[4])
    df["sample_id"] = df["sample_id"].where(df.index != 5, sid)
    errors = validate_table("metadata", df)
    assert errors == [f"row 5: sample_id: '{sid}' is not unique (it appears in an earlier row)"]


def test_tiles_and_blocks_reject_bad_rows(dataset: Path) -> None:
    tiles = read_table(dataset / layout.TILES_TABLE)
    tiles.loc[0, "nodata_fraction"] = -0.1
    assert validate_table("tiles", tiles)[0].startswith("row 0: nodata_fraction: -0.1 is less")
    blocks = read_table(dataset / layout.BLOCKS_TABLE)
    blocks.loc[1, "p4_tile"] = "01bc_r1_c1"
    assert validate_table("blocks", blocks)[0].startswith("row 1: p4_tile: '01bc_r1_c1'")


def test_reference_table_needs_set_folders(export: Path) -> None:
    df = pd.read_csv(next(export.glob("*/metadata/metadata.csv")))
    df.loc[0, "target_path"] = "patches/01bc_b00_00_s000.jpg"
    errors = validate_table("reference-metadata", df)
    assert errors and errors[0].startswith("row 0: target_path:"), errors


def test_max_errors_caps_the_report(dataset: Path) -> None:
    df = _metadata(dataset)
    for col in ["iou_p1", "iou_p2", "iou_p3", "iou_p4", "x_norm", "y_norm"]:
        df[col] = 5.0
    errors = validate_table("metadata", df, max_errors=3)
    assert len(errors) == 4
    assert errors[-1].startswith("... more errors not shown")


def test_vectorised_checks_agree_with_jsonschema(dataset: Path) -> None:
    """Every cell the row schema rejects is found by the vectorised checks, and vice versa."""
    df = _metadata(dataset)
    schema = load_schema("metadata")
    rng = random.Random(7)
    bad_values: list[Any] = [-5.0, 1.5, 360.0, 1e9, "x", None, 0.5, -0.0]
    df = df.astype(object)
    for i in range(len(df)):
        df.iat[i, rng.randrange(len(df.columns))] = rng.choice(bad_values)
    check = Draft202012Validator(schema)
    expected: set[tuple[int, str]] = set()
    for i, row in enumerate(df.to_dict("records")):
        cells = {k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in row.items()}
        cells = {k: v for k, v in cells.items() if v is not None}  # a missing cell: no value
        for err in check.iter_errors(cells):
            col = err.absolute_path[0] if err.absolute_path else err.message.split("'")[1]
            expected.add((i, str(col)))
    errors = validate_table("metadata", df, max_errors=10_000)
    assert len(expected) >= len(df) // 2  # most injected values are bad ones
    found_cols = {e.split(": ")[1] for e in errors}
    assert found_cols == {c for _, c in expected}
    for e in errors:  # the first row reported for a rule is one jsonschema rejects too
        first = int(e.split(":")[0].removeprefix("row "))
        assert (first, e.split(": ")[1]) in expected, e


# ----------------------------------------------------------------------------- the fast checker


def _mutations(doc: Any, rng: random.Random) -> Iterator[Any]:
    """Random single edits of a document: changed, removed and added values at every depth."""
    junk: list[Any] = [None, True, 0, -1, 1.5, 400.0, "", "x", [], {}, [1, 2], {"a": 1}, 1e300]

    def nodes(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
        yield path
        if isinstance(node, dict):
            for k, v in node.items():
                yield from nodes(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from nodes(v, (*path, i))

    paths = list(nodes(doc))[1:]
    for _ in range(600):
        new = copy.deepcopy(doc)
        path = rng.choice(paths)
        parent = new
        for p in path[:-1]:
            parent = parent[p]
        action = rng.random()
        if action < 0.6:
            parent[path[-1]] = rng.choice(junk)
        elif action < 0.8:
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[f"extra{rng.randrange(9)}"] = rng.choice(junk)
        else:
            parent.append(rng.choice(junk))
        yield new


@pytest.mark.parametrize("name", ["sample", "city", "sidecar", "manifest"])
def test_fast_gate_agrees_with_jsonschema_on_mutations(
    name: str,
    sample_doc: dict[str, Any],
    city_doc: dict[str, Any],
    sidecar_doc: dict[str, Any],
    manifest_doc: dict[str, Any],
) -> None:
    doc = {"sample": sample_doc, "city": city_doc, "sidecar": sidecar_doc}.get(name, manifest_doc)
    reject = _fast_reject(name)
    assert reject(doc) is None
    rng = random.Random(11)
    for mutated in _mutations(doc, rng):
        assert (reject(mutated) is None) == (validate_json(name, mutated) == []), mutated


BREAKS: list[tuple[str, str, Mutation]] = [
    *[("sample", case, mutate) for case, mutate, _ in SAMPLE_BREAKS],
    *[("city", case, mutate) for case, mutate, _ in CITY_BREAKS],
    *[("sidecar", case, mutate) for case, mutate, _ in SIDECAR_BREAKS],
    *[("manifest", case, mutate) for case, mutate, _ in MANIFEST_BREAKS],
    ("manifest", "recipe tile size 8", _set("recipe.grid.tile_size", 8)),
]


def test_fast_gate_agrees_with_jsonschema_on_the_suite(
    dataset: Path,
    city_doc: dict[str, Any],
    sidecar_doc: dict[str, Any],
    manifest_doc: dict[str, Any],
    reference_city: Any,
) -> None:
    """fastjsonschema (the gate) and jsonschema accept every valid document of this suite, and
    both reject every broken document above (jsonschema through validate_json, which also
    rejects NaN)."""
    synthetic = copy.deepcopy(city_doc)
    synthetic["source"] = {
        "kind": "synthetic", "seed": 3, "size": 768, "gsd": 0.25, "center_lonlat": [139.7, 35.7],
    }  # fmt: skip
    valid = [("sample", _json(dataset / rel)) for rel in _sample_paths(dataset)]
    valid += [("city", city_doc), ("city", synthetic), ("sidecar", sidecar_doc)]
    valid += [("sidecar", reference_city.sidecar), ("manifest", manifest_doc)]
    valid += [("recipe", manifest_doc["recipe"])]
    for name, doc in valid:
        assert validate_json(name, doc) == [], name
        assert _fast_reject(name)(doc) is None, name
    docs = {
        "sample": valid[0][1],
        "city": city_doc,
        "sidecar": sidecar_doc,
        "manifest": manifest_doc,
    }
    for name, case, mutate in BREAKS:
        doc = copy.deepcopy(docs[name])
        mutate(doc)
        assert validate_json(name, doc), (name, case)
        assert _fast_reject(name)(doc) is not None, (name, case)


def test_fast_gate_reads_prefix_items(sidecar_doc: dict[str, Any]) -> None:
    """prefixItems (2020-12) reaches fastjsonschema as draft 7's array items: [lat, lng]."""
    reject = _fast_reject("sidecar")
    sidecar_doc["left_mid"] = [sidecar_doc["left_mid"][1], 95.0]  # lng 95 is fine, lat is not
    assert validate_json("sidecar", sidecar_doc) and reject(sidecar_doc) is not None
    sidecar_doc["left_mid"] = [-89.0, 179.0]
    assert validate_json("sidecar", sidecar_doc) == [] and reject(sidecar_doc) is None


def test_fast_gate_refuses_keywords_without_a_draft7_form() -> None:
    with pytest.raises(ValueError, match="unevaluatedProperties"):
        _draft7({"type": "object", "unevaluatedProperties": False})


def test_a_file_only_the_gate_rejects_is_still_reported(dataset: Path, tmp_path: Path) -> None:
    """fastjsonschema's pattern $ does not match before a final newline (jsonschema's does)."""
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    doc["image"] += "\n"
    (tmp_path / rel).parent.mkdir(parents=True)
    (tmp_path / rel).write_text(json.dumps(doc))
    assert validate_json("sample", doc) == []
    errors = validate_sample_jsons(tmp_path, [rel])
    assert len(errors) == 1 and "image must match pattern" in errors[0], errors


# ----------------------------------------------------------------------------- speed


def test_table_of_90000_rows_is_fast(dataset: Path) -> None:
    df = _metadata(dataset)
    big = pd.concat([df] * (90_000 // len(df) + 1), ignore_index=True).iloc[:90_000].copy()
    big["sample_id"] = [f"{CITY}_b00_00_s{i:05d}" for i in range(len(big))]
    t0 = time.perf_counter()
    assert validate_table("metadata", big) == []
    assert time.perf_counter() - t0 < 5.0


def test_many_sample_jsons_are_fast(dataset: Path, tmp_path: Path) -> None:
    """3,000 files within the budget of 90,000 in 60 s (measured: about 0.1 s per 1,000)."""
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    folder = tmp_path / Path(rel).parent
    folder.mkdir(parents=True)
    paths = []
    for i in range(3_000):
        sid = f"{doc['city_id']}_b00_00_s{i:04d}"
        doc.update(sample_id=sid, image=f"{sid}.jpg", sample_index=i,
                   image_path=f"{Path(rel).parent.as_posix()}/{sid}.jpg")  # fmt: skip
        (folder / f"{sid}.json").write_text(json.dumps(doc))
        paths.append(f"{Path(rel).parent.as_posix()}/{sid}.json")
    t0 = time.perf_counter()
    assert validate_sample_jsons(tmp_path, paths) == []
    assert time.perf_counter() - t0 < 3_000 / 90_000 * 60
