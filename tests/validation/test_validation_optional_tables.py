"""The tables later steps add (score's misregistration.csv, sample --poses' poses/report.csv) are
checked against their schemas when they are there."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml

from bearing_data import layout
from bearing_data.build import build_recipe_file
from bearing_data.curation import score_dataset
from bearing_data.validation import check_dataset


def built_with_scores(tmp: Path) -> Path:
    recipe = {"name": "v", "seed": 1, "sampling": {"per_block": 2},
              "cities": [{"id": "v1bc", "synthetic": {"seed": 2, "size": 768,
                                                       "query": {"gap": 0.25}}}]}  # fmt: skip
    (tmp / "r.yaml").write_text(yaml.safe_dump(recipe))
    root = tmp / "ds"
    build_recipe_file(tmp / "r.yaml", root)
    score_dataset(root)
    return root


def test_misregistration_table_is_checked(tmp_path: Path) -> None:
    root = built_with_scores(tmp_path)
    assert (root / layout.MISREGISTRATION).is_file()
    report = check_dataset(root)
    assert report.ok and "schema.misregistration" in report.checks, report.findings
    table = pd.read_csv(root / layout.MISREGISTRATION, dtype=str)
    table.loc[1, "shift_m"] = "far"
    table.to_csv(root / layout.MISREGISTRATION, index=False)
    found = [f for f in check_dataset(root).findings if f.check == "schema.misregistration"]
    assert len(found) == 1 and "row 1" in found[0].location, found
    (root / layout.MISREGISTRATION).write_text("block_id\nv1bc_b00_00\n")
    found = [f for f in check_dataset(root).findings if f.check == "columns"]
    assert any(layout.MISREGISTRATION in f.location for f in found), found
