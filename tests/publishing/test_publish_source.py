"""The dataset to publish: no split column gives one train split, a folder that is not a
dataset and a dataset that fails validation are refused (unless --force)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from bearing_data import layout

from .conftest import REPO_ID, front_matter, invoke, load, one_line_error, rewrite_metadata, stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


def test_no_split_column_publishes_one_train_split(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "nosplit"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    rewrite_metadata(root, meta.drop(columns=["split"]))
    out = tmp_path / "hub"
    report = stage(root, out)
    assert any("no split column" in n for n in report.notes)
    card = front_matter(out)
    assert [c["config_name"] for c in card["configs"]] == ["satellite-view", "uav-view", "tiles"]
    ds = load(out, "satellite-view", tmp_path / "cache")
    assert list(ds) == ["train"] and ds["train"].num_rows == len(meta)
    assert "no split column" in (out / "README.md").read_text()


def test_dataset_failing_validation(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "broken"
    shutil.copytree(dataset, root)
    sat = pd.read_csv(root / layout.METADATA, dtype=str)["sat_path"].iloc[0]
    (root / sat).write_bytes((root / sat).read_bytes()[:-100])  # truncated JPEG
    out = tmp_path / "hub"
    result = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run"])
    one_line_error(result, 1, "fails validation")
    assert "--force" in result.output
    assert not out.exists()
    forced = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run", "--force"])
    assert forced.exit_code == 0, forced.output
    assert "fails validation" in forced.output
    assert "published anyway (`--force`)" in (out / "README.md").read_text()


def test_not_a_dataset(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = invoke(["publish", tmp_path / "empty", "--repo-id", REPO_ID, "--dry-run"])
    one_line_error(result, 1, "not a bearing-data dataset")
    assert not (tmp_path / "empty-hub").exists()
