"""The dataset card: front matter (licence, configs, splits, features, counts), the licence
caveat, the counts per split and city, the split and its leakage, and size categories."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data import layout
from bearing_data.provenance import software_versions
from bearing_data.publishing import size_category

from .conftest import REPO_ID, SPLIT_OF, expected_rows, front_matter, stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


def test_card(hub_a: Path, source: pd.DataFrame) -> None:
    card = front_matter(hub_a)
    assert card["license"] == "other"
    assert card["size_categories"] == ["n<1K"]
    names = [c["config_name"] for c in card["configs"]]
    assert names == ["satellite-view", "uav-view", "tiles"]
    sat = card["configs"][0]
    assert sat["default"] is True
    assert [f["split"] for f in sat["data_files"]] == ["train", "validation", "test"]
    assert sat["data_files"][1]["path"] == "data/satellite-view/validation-*.parquet"
    for info in card["dataset_info"]:
        dtypes = {f["name"]: f["dtype"] for f in info["features"]}
        assert dtypes["image"] == "image"
    sat_info = card["dataset_info"][0]
    counts = {s["name"]: s["num_examples"] for s in sat_info["splits"]}
    assert counts == {s: len(expected_rows(source, "satellite-view", s)) for s in counts}
    text = (hub_a / "README.md").read_text()
    excluded = int((source["split"] == "excluded").sum())
    assert f"{excluded:,} samples marked `excluded`" in text
    assert "## Samples per split and city" in text and "`t2bc`" in text
    assert "responsible for having the right to redistribute" in text
    assert f'load_dataset("{REPO_ID}", "satellite-view")' in text
    assert "No leakage report was recorded." in text
    v = software_versions()
    assert f"Written by bearing-data {v['bearing-data']}, python {v['python']}" in text
    assert f"numpy {np.__version__}" in text
    assert str(hub_a) not in text and str(hub_a.parent) not in text


def test_size_categories() -> None:
    assert [size_category(n) for n in (0, 999, 1000, 90_000, 100_000, 5_000_000)] == [
        "n<1K", "n<1K", "1K<n<10K", "10K<n<100K", "100K<n<1M", "1M<n<10M",
    ]  # fmt: skip


def test_card_reports_the_split_and_its_leakage(dataset: Path, tmp_path: Path) -> None:
    from bearing_data.splits import split_dataset

    root = tmp_path / "split"
    shutil.copytree(dataset, root)
    split_dataset(root, strategy="block", seed=3)
    out = tmp_path / "hub"
    stage(root, out)
    text = (out / "README.md").read_text()
    assert "Made by `bearing-data split`: strategy `block`, seed 3" in text
    assert "| validation vs train |" in text and "| test vs validation |" in text
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    card = front_matter(out)
    counts = {s["name"]: s["num_examples"] for s in card["dataset_info"][0]["splits"]}
    assert counts == {SPLIT_OF[str(k)]: int(v) for k, v in meta["split"].value_counts().items()}
