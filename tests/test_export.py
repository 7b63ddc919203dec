"""Reference-layout export and the block preview, reopened the way their readers open them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.io.tables import REFERENCE_COLUMNS, REFERENCE_PYRAMID_COLUMNS
from bearing_data.recipes import parse_recipe
from bearing_data.validation.tables import validate_table


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "two-cities"
    recipe = parse_recipe(
        {
            "name": "two",
            "seed": 1,
            "sampling": {"per_block": 4},
            "cities": [
                {"id": "37bc", "synthetic": {"seed": 5, "size": 768, "center": [103.82, 1.35]}},
                {"id": "38bc", "synthetic": {"seed": 6, "size": 512, "center": [-122.42, 37.77]}},
            ],
        },
        root.parent,
    )
    build(recipe, root)
    return root


def test_export_reference_layout(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "ref"
    result = CliRunner().invoke(app, ["export-reference", str(dataset), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [
        "EXPORT.txt",
        "c2m_25512p-25768p_all_b2_s4",
        "sat_25512p_38bc_b1_s4",
        "sat_25768p_37bc_b2_s4",
    ]
    sets = {p.name: p for p in out.iterdir() if p.is_dir()}
    city_set = next(n for n in sets if n.startswith("sat_") and "_37bc_" in n)
    assert re.fullmatch(r"sat_\w+_37bc_b2_s4", city_set)
    meta = pd.read_csv(sets[city_set] / "metadata" / "metadata.csv")
    assert tuple(meta.columns) == REFERENCE_COLUMNS + REFERENCE_PYRAMID_COLUMNS
    assert len(meta) == 4 * 4
    tag = city_set.split("_")[1]
    for _, row in meta.iterrows():
        for col in ("p1_path", "p2_path", "p3_path", "p4_path", "target_path"):
            img = cv2.imread(row[col])  # exactly how the reference loader opens it
            assert img is not None and img.shape == (256, 256, 3)
        # The reference test script recovers the city id this way.
        assert re.search(rf"{tag}_([^_]{{2,4}})_", row["target_path"]).group(1) == "37bc"
    own = pd.read_csv(dataset / "metadata.csv")
    own = own[own.city_id == "37bc"].reset_index(drop=True)
    for col in ("x_norm", "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina", "theta"):
        assert (meta[col] == own[col]).all()
    merged = next(n for n in sets if n.startswith("c2m_"))
    assert len(pd.read_csv(sets[merged] / "metadata" / "metadata.csv")) == 4 * 4 + 1 * 4


def test_export_relative_paths(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "ref"
    result = CliRunner().invoke(
        app, ["export-reference", str(dataset), "--out", str(out), "--paths", "relative"]
    )
    assert result.exit_code == 0, result.output
    csv = next(out.glob("sat_*_38bc_*/metadata/metadata.csv"))
    meta = pd.read_csv(csv)
    assert all(not Path(p).is_absolute() and (out / p).is_file() for p in meta["target_path"])


def test_export_pyramid_columns(dataset: Path, tmp_path: Path) -> None:
    """pyr / alt / alt_norm / fov of a 0.25 m city: level 2 of the reference pyramid, its
    camera altitude 102.2628 m x 2, a 64 m patch, and the sample's camera height over alt."""
    out = tmp_path / "ref"
    assert (
        CliRunner().invoke(app, ["export-reference", str(dataset), "--out", str(out)]).exit_code
        == 0
    )
    csv = next(out.glob("sat_*_37bc_*/metadata/metadata.csv"))
    meta = pd.read_csv(csv)
    assert validate_table("reference-metadata", meta) == []
    assert (meta["pyr"] == 2).all()
    assert np.allclose(meta["alt"], 102.2628 * 2)
    assert np.allclose(meta["fov"], 64.0)
    own = pd.read_csv(dataset / "metadata.csv")
    own = own[own.city_id == "37bc"].reset_index(drop=True)
    heights = [
        json.loads((dataset / rel).read_text())["camera"]["height_above_ground_m"]
        for rel in own["json_path"]
    ]
    assert np.allclose(meta["alt_norm"], np.array(heights) / (102.2628 * 2))
    assert np.allclose(meta["alt_norm"], 1.0, atol=2e-3)  # the default camera flies at the level


def test_export_refuses_non_empty_folder(dataset: Path, tmp_path: Path) -> None:
    (tmp_path / "ref").mkdir()
    (tmp_path / "ref" / "x").write_text("x")
    result = CliRunner().invoke(
        app, ["export-reference", str(dataset), "--out", str(tmp_path / "ref")]
    )
    assert result.exit_code == 1
    assert result.output.startswith("Error:") and "not empty" in result.output
    assert [p.name for p in (tmp_path / "ref").iterdir()] == ["x"]


def test_preview_writes_contact_sheet(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "block.png"
    result = CliRunner().invoke(
        app,
        [
            "preview",
            str(dataset),
            "--city",
            "37bc",
            "--block",
            "1,0",
            "--poses",
            "3",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] == 1024 and img.shape[1] > 1024
    bad = CliRunner().invoke(app, ["preview", str(dataset), "--block", "9,9", "--out", str(out)])
    assert bad.exit_code == 1 and "no samples" in bad.output
