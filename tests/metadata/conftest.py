"""Fixtures of the metadata tests: one small dataset (two synthetic cities, UAV views for
some samples, a query view for others, a split column), built once per session.

The ``query_path`` column stands in for the query epoch of issue #16: copies of the
satellite-view patches under ``query/``, for every other sample.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data import layout
from bearing_data.build import build
from bearing_data.io.manifest import update_manifest
from bearing_data.io.staging import staged
from bearing_data.io.tables import table_to_csv
from bearing_data.recipes import parse_recipe

REPO = Path(__file__).resolve().parents[2]


def rewrite_metadata(root: Path, meta: pd.DataFrame) -> None:
    """Replace metadata.csv, with the manifest brought up to date."""
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(meta))
        update_manifest(stage, {})


@pytest.fixture(scope="session")
def meta_ds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    recipe = {
        "name": "meta-demo",
        "description": "Two small synthetic cities.",
        "seed": 7,
        "sampling": {"per_block": 2},
        "cities": [
            {"id": "m1bc", "synthetic": {"seed": 1, "size": 768, "center": [139.69, 35.67]}},
            {"id": "m2bc", "synthetic": {"seed": 2, "size": 512, "center": [121.56, 25.03]}},
        ],
        "uav": {"per_block": 1},
    }
    root = tmp_path_factory.mktemp("metadata") / "ds"
    build(parse_recipe(recipe, REPO / "recipes"), root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    query = []
    for i, sat in enumerate(meta["sat_path"]):
        if i % 2:
            query.append("")
            continue
        rel = "query/" + sat.split("/", 1)[1]
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / sat, root / rel)
        query.append(rel)
    meta["query_path"] = query
    labels = np.array(["train", "val", "test", "train"])
    meta["split"] = labels[(meta["block_x"].astype(int) * 2 + meta["block_y"].astype(int)) % 4]
    rewrite_metadata(root, meta)
    return root
