"""Fixtures of the model tests: a tiny satellite-view dataset with a block split and a tiny
model config (32 px inputs), so that every test runs in well under a second of CPU.

The dataset: one 768 px synthetic city (3 x 3 tiles, 2 x 2 blocks), 6 poses per block (UAV
views rendered for 2 of them), split by whole blocks (``bearing-data split --strategy block``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

pytest.importorskip("torch")

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.recipes import parse_recipe
from bearing_data.splits import parse_ratios, split_dataset

#: A model small enough for unit tests (the architecture of recipes/model-tiny.yaml, narrower).
TINY: dict[str, Any] = {
    "model": {
        "backbone": "tiny",
        "freeze_backbone": False,
        "tiny_channels": [8, 16],
        "tiny_strides": [2, 2],
        "image_size": 32,
        "clusters": 2,
        "dim": 16,
        "rce_hidden": [8, 16],
        "head_hidden": [32, 16],
    },
    "data": {"samples_per_block": 2},
    "train": {"batch_size": 4, "lr": 1.0e-3, "log_every": 1, "threads": 2, "epochs": 1},
}


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """24 samples on a 768 px city; blocks split 2 / 1 / 1 into train / val / test."""
    root = tmp_path_factory.mktemp("model") / "ds"
    recipe = parse_recipe(
        {
            "name": "model-test",
            "seed": 5,
            "sampling": {"per_block": 6},
            "cities": [{"id": "m1bc", "synthetic": {"seed": 11, "size": 768}}],
            "uav": {"per_block": 2},
        },
        root.parent,
    )
    build(recipe, root)
    split_dataset(root, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=1)
    return root


@pytest.fixture(scope="session")
def query_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny dataset's layout with a synthetic query epoch at gap 1.0 (query_path patches)
    and UAV views rendered from it, split the same way."""
    root = tmp_path_factory.mktemp("model-query") / "ds"
    recipe = parse_recipe(
        {
            "name": "model-query-test",
            "seed": 5,
            "sampling": {"per_block": 6},
            "cities": [{"id": "m1bc", "synthetic": {"seed": 11, "size": 768,
                                                    "query": {"gap": 1.0}}}],
            "uav": {"per_block": 2, "source": "query"},
        },
        root.parent,
    )  # fmt: skip
    build(recipe, root)
    split_dataset(root, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=1)
    return root


@pytest.fixture
def tiny_config() -> dict[str, Any]:
    """A fresh copy of the tiny config as a mapping (tests may edit it)."""
    return {k: dict(v) for k, v in TINY.items()}


def ok(*args: object) -> Any:
    """Run a command through the CLI; it must succeed."""
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


@pytest.fixture(scope="session")
def trained_run(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run trained for 3 steps through the CLI (the tiny config with --set overrides)."""
    run = tmp_path_factory.mktemp("run") / "run"
    cfg = tmp_path_factory.mktemp("cfg") / "tiny.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "model": {"backbone": "tiny", "freeze_backbone": False, "image_size": 32,
                          "tiny_channels": [8, 16], "tiny_strides": [2, 2], "clusters": 2,
                          "dim": 16, "rce_hidden": [8], "head_hidden": [16]},
                "data": {"samples_per_block": 2},
                "train": {"batch_size": 4, "epochs": 1, "lr": 1e-3, "log_every": 1},
            }
        )
    )  # fmt: skip
    ok("train", tiny_dataset, "--config", cfg, "--out", run, "--set", "train.max_steps=3")
    return run
