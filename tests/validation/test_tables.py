"""Tables against their row schemas (bearing_data.validation.tables): the builder's and the
export's tables validate, optional columns in any order after the core, every broken cell,
column or id is reported once with its first row; 90,000 rows are checked fast.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from jsonschema import Draft202012Validator

from bearing_data import layout
from bearing_data.io.tables import METADATA_COLUMNS, REFERENCE_COLUMNS, read_table
from bearing_data.schemas import load_schema
from bearing_data.validation.tables import validate_csv, validate_table

CITY = "01bc"  # the city of the conftest dataset
TABLES = {"metadata": METADATA_COLUMNS, "reference-metadata": REFERENCE_COLUMNS}


@pytest.mark.parametrize("name", ["metadata", "tiles", "blocks", "reference-metadata"])
def test_row_schemas_list_their_columns(name: str) -> None:
    schema = load_schema(name)
    assert schema["x-columns"] == schema["required"]
    assert set(schema["x-columns"]) | set(schema.get("x-optional-columns", [])) == set(
        schema["properties"]
    )
    if name in TABLES:
        assert tuple(schema["x-columns"]) == TABLES[name]


@pytest.mark.parametrize(
    ("name", "table"),
    [("metadata", layout.METADATA), ("tiles", layout.TILES_TABLE), ("blocks", layout.BLOCKS_TABLE)],
)
def test_tables_validate(dataset: Path, name: str, table: str) -> None:
    assert validate_csv(name, dataset / table) == []
    df = read_table(dataset / table)  # as the library itself reads it
    assert len(df) > 0
    assert validate_table(name, df) == []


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


# ----------------------------------------------------------------------------- scale


def test_table_of_90000_rows_validates(dataset: Path) -> None:
    """A 90k-row table (the paper's size) passes; its speed is measured by
    benchmarks/validate_speed.py, not here."""
    df = _metadata(dataset)
    big = pd.concat([df] * (90_000 // len(df) + 1), ignore_index=True).iloc[:90_000].copy()
    big["sample_id"] = [f"{CITY}_b00_00_s{i:05d}" for i in range(len(big))]
    assert validate_table("metadata", big) == []
