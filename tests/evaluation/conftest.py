"""Fixtures of the evaluator's tests: one small satellite-view dataset with a split column.

A 1024 px synthetic city at 0.25 m/px (4 x 4 tiles, 3 x 3 blocks) with 100 poses per block:
900 samples. The split column is added here (the fixture's own rule: sample_index < 70 is
test, < 85 train, the rest val), as ``bearing-data split`` would.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from typer.testing import CliRunner

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.evaluation import EvalDataset, Route, generate_routes
from bearing_data.io.tables import table_to_csv
from bearing_data.recipes import parse_recipe

CITY = "e1bc"


def invoke(*args: object) -> Any:
    """Run a command through the CLI."""
    return CliRunner().invoke(app, [str(a) for a in args])


def ok(*args: object) -> Any:
    """Run a command through the CLI; it must succeed."""
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    return result


def build_dataset(root: Path, *, size: int = 1024, per_block: int = 100, gsd: float = 0.25,
                  city: str = CITY, seed: int = 2) -> Path:  # fmt: skip
    """Build a one-city synthetic dataset and add a split column to its metadata."""
    recipe = parse_recipe(
        {
            "name": "eval-test",
            "seed": 7,
            "sampling": {"per_block": per_block},
            "cities": [{"id": city, "synthetic": {"seed": seed, "size": size, "gsd": gsd}}],
        },
        root.parent,
    )
    build(recipe, root)
    meta = pd.read_csv(root / "metadata.csv", dtype={"city_id": str})
    idx = meta["sample_index"]
    meta["split"] = ["test" if i < 70 else ("train" if i < 85 else "val") for i in idx]
    (root / "metadata.csv").write_text(table_to_csv(meta))
    return root


@pytest.fixture(scope="session")
def sat_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """900 satellite-view samples on a 1024 px city; 630 of them in the test split."""
    return build_dataset(tmp_path_factory.mktemp("eval") / "ds")


@pytest.fixture(scope="module")
def ds(sat_dataset: Path) -> EvalDataset:
    """The satellite-view dataset as the evaluator opens it (a module may override it)."""
    return EvalDataset(sat_dataset)


@pytest.fixture(scope="module")
def routes(ds: EvalDataset) -> list[Route]:
    """Four generated routes on the city (seed 0)."""
    return generate_routes(ds, CITY, 4, seed=0)
