"""Fixtures of the publishing tests: one small demo dataset with a split column, staged for
the Hub with the default options and with small shards, and the helpers the tests share.

No test reaches the network: the Hub's offline switches are set here, before ``datasets`` or
``huggingface_hub`` are imported, and ``HfApi`` is replaced in every upload test. The test
modules skip themselves when the ``publish`` extra (or ``datasets``) is missing.
"""

from __future__ import annotations

import os

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["HF_DATASETS_OFFLINE"] = "1"

import hashlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml
from numpy.typing import NDArray
from typer.testing import CliRunner, Result

from bearing_data import layout
from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.io.manifest import update_manifest
from bearing_data.io.staging import staged
from bearing_data.io.tables import table_to_csv
from bearing_data.publishing import PublishOptions, PublishReport, publish, validation_summary
from bearing_data.recipes import parse_recipe

REPO = Path(__file__).resolve().parents[2]
REPO_ID = "tester/bearing-demo"
TOKEN = "hf_TESTtokenNEVERprintedXYZ0123456789"
SPLIT_OF = {"train": "train", "val": "validation", "test": "test"}


def digest_tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def read_bgr(path: Path) -> NDArray[np.uint8]:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, path
    return np.asarray(image, dtype=np.uint8)


def invoke(args: list[object]) -> Result:
    return CliRunner().invoke(app, [str(a) for a in args])


def front_matter(out: Path) -> dict[str, Any]:
    text = (out / "README.md").read_text()
    assert text.startswith("---\n")
    data: dict[str, Any] = yaml.safe_load(text.split("---\n")[1])
    return data


def rewrite_metadata(root: Path, meta: pd.DataFrame) -> None:
    """Replace metadata.csv, with the manifest brought up to date."""
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(meta))
        update_manifest(stage, {})


def one_line_error(result: Result, code: int, text: str) -> None:
    assert result.exit_code == code, result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("Error:")]
    assert len(errors) == 1 and text in errors[0], result.output
    assert "Traceback" not in result.output


# --------------------------------------------------------------------------- the fixtures
@pytest.fixture(scope="session")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo recipe at 3 poses per block (UAV views rendered for 2 of them) plus a second
    512 px city, and a split column (train/val/test/excluded by block)."""
    recipe = yaml.safe_load((REPO / "recipes" / "demo.yaml").read_text())
    recipe["sampling"]["per_block"] = 3
    recipe["uav"] = {**recipe.get("uav", {}), "per_block": 2}
    recipe["cities"].append(
        {"id": "t2bc", "synthetic": {"seed": 4, "size": 512, "center": [121.56, 25.03]}}
    )
    root = tmp_path_factory.mktemp("publish") / "demo"
    build(parse_recipe(recipe, REPO / "recipes"), root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    assert (meta["uav_path"] != "").sum() == 2 * len(meta) // 3
    block = meta["block_x"].astype(int) * 7 + meta["block_y"].astype(int)
    labels = np.array(["train", "train", "val", "test", "train", "excluded"])
    meta["split"] = labels[block.to_numpy() % len(labels)]
    meta.loc[meta["city_id"] == "t2bc", "split"] = "test"
    rewrite_metadata(root, meta)
    passed, _, messages = validation_summary(root)
    assert passed, messages[:3]
    return root


def stage(dataset: Path, out: Path, **kwargs: Any) -> PublishReport:
    """``publish --dry-run`` into ``out`` with the options ``kwargs``."""
    return publish(dataset, PublishOptions(REPO_ID, **kwargs), out=out, dry_run=True)


@pytest.fixture(scope="session")
def hub_a(dataset: Path) -> Path:
    out = dataset.parent / "hub-a"
    stage(dataset, out)
    return out


@pytest.fixture(scope="session")
def hub_small_shards(dataset: Path) -> tuple[Path, PublishReport]:
    out = dataset.parent / "hub-small"
    return out, stage(dataset, out, max_shard_mb=0.5, rows_per_group=10)


@pytest.fixture(scope="session")
def source(dataset: Path) -> pd.DataFrame:
    return pd.read_csv(dataset / layout.METADATA, dtype=str, keep_default_na=False)


def load(out: Path, config: str, cache: Path) -> Any:
    import datasets

    datasets.disable_progress_bars()
    return datasets.load_dataset(str(out), config, cache_dir=str(cache))


def expected_rows(source: pd.DataFrame, config: str, split: str) -> pd.DataFrame:
    keep = source["split"].map(SPLIT_OF) == split
    if config == "uav-view":
        keep &= source["uav_path"] != ""
    return source[keep].reset_index(drop=True)
