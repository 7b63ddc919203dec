"""score's image-vs-query misregistration: a query whose georeference is offset by a known
amount (the same pixels, the transform moved) is reported at that shift, per block."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from affine import Affine

from bearing_data.build import build_recipe_file
from bearing_data.curation import score_dataset
from bearing_data.validation import check_dataset, validate_table
from tests.build.test_build_query import UTM, X0, Y0, texture, write_tif

GSD = 0.5
EAST_M, NORTH_M = 1.5, -1.0  # the query's content 1.5 m east and 1 m south of the image's


@pytest.fixture(scope="module")
def scored(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("misreg")
    big = texture(1124, 8)
    m = 50  # the image is the texture's centre; the query all of it, so it covers the image
    write_tif(tmp / "a.tif", big[m:-m, m:-m], UTM,
              Affine(GSD, 0, X0 + m * GSD, 0, -GSD, Y0 - m * GSD))  # fmt: skip
    # the same pixels with the transform moved: every feature lands EAST_M, NORTH_M away
    write_tif(tmp / "q.tif", big, UTM, Affine(GSD, 0, X0 + EAST_M, 0, -GSD, Y0 + NORTH_M))
    recipe = {"name": "misreg", "sampling": {"per_block": 1},
              "cities": [{"id": "mr", "image": "a.tif", "query": {"image": "q.tif"}}]}  # fmt: skip
    (tmp / "r.yaml").write_text(yaml.safe_dump(recipe))
    build_recipe_file(tmp / "r.yaml", tmp / "ds")
    return tmp / "ds"


def test_the_known_shift_is_reported_per_block(scored: Path) -> None:
    report = score_dataset(scored)
    table = pd.read_csv(scored / "misregistration.csv", dtype={"block_id": str, "city_id": str})
    assert validate_table("misregistration", table) == []
    assert len(table) == 9  # 1024 px: 3 x 3 blocks
    # image frame: x east, y down (south) on this north-up grid
    np.testing.assert_allclose(table["dx_m"], EAST_M, atol=0.1)
    np.testing.assert_allclose(table["dy_m"], -NORTH_M, atol=0.1)
    np.testing.assert_allclose(table["shift_m"], np.hypot(EAST_M, NORTH_M), atol=0.1)
    assert (table["response"] > 0.5).all()
    assert report.misregistration is not None
    assert report.misregistration["median_m"] == pytest.approx(np.hypot(EAST_M, NORTH_M), abs=0.1)
    section = json.loads((scored / "manifest.json").read_text())["scores"]["misregistration"]
    assert section["table"] == "misregistration.csv" and section["blocks"] == 9
    assert section["max_m"] >= section["p95_m"] >= section["median_m"]
    assert check_dataset(scored).ok


def test_a_dataset_without_query_writes_no_table(tmp_path: Path) -> None:
    write_tif(tmp_path / "a.tif", texture(512, 1), UTM, Affine(GSD, 0, X0, 0, -GSD, Y0))
    recipe = {"name": "plain", "sampling": {"per_block": 1},
              "cities": [{"id": "pl", "image": "a.tif"}]}  # fmt: skip
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(recipe))
    build_recipe_file(tmp_path / "r.yaml", tmp_path / "ds")
    report = score_dataset(tmp_path / "ds")
    assert report.misregistration is None and not (tmp_path / "ds/misregistration.csv").exists()
    scores = json.loads((tmp_path / "ds/manifest.json").read_text())["scores"]
    assert "misregistration" not in scores
