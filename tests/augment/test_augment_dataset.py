"""Augmenting a dataset: the paper protocol, test variants, the CLI, UAV views."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from bearing_data.augment import (
    CONDITIONS,
    SPECS,
    augment_dataset,
)
from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.io.manifest import update_manifest
from bearing_data.io.staging import staged
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.recipes import parse_recipe
from bearing_data.seeds import weather_seed


def digest_tree(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def add_split(root: Path) -> None:
    """A split column (70/20/10 by sample index), written the way a command would."""
    meta = read_table(root / "metadata.csv")
    idx = meta["sample_index"] % 10
    meta["split"] = np.where(idx < 7, "train", np.where(idx < 9, "val", "test"))
    with staged(root) as stage:
        stage.write_text("metadata.csv", table_to_csv(meta))
        update_manifest(stage, {})


def make_dataset(parent: Path, *, per_block: int, patch_size: int = 256) -> Path:
    recipe = parse_recipe(
        {
            "name": "aug",
            "seed": 5,
            "sampling": {"per_block": per_block, "patch_size": patch_size},
            "cities": [{"id": "a1bc", "synthetic": {"seed": 2, "size": 512}}],
        },
        parent,
    )
    root = parent / "ds"
    build(recipe, root)
    return root


@pytest.fixture(scope="module")
def base_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One 512 px synthetic city, one block, 50 samples of 256 px (no split column)."""
    return make_dataset(tmp_path_factory.mktemp("aug"), per_block=50)


@pytest.fixture
def plain(base_dataset: Path, tmp_path: Path) -> Path:
    """A fresh copy of the base dataset without a split column."""
    root = tmp_path / "plain"
    shutil.copytree(base_dataset, root)
    return root


@pytest.fixture
def dataset(plain: Path) -> Path:
    """A fresh copy with a split column: 35 train, 10 val, 5 test."""
    add_split(plain)
    return plain


def invoke(*args: object) -> Any:
    return CliRunner().invoke(app, [str(a) for a in args])


# --------------------------------------------------------------------- paper protocol
def test_paper_protocol(dataset: Path) -> None:
    before = digest_tree(dataset)
    report = augment_dataset(dataset)
    meta = read_table(dataset / "metadata.csv")
    train = meta[meta["split"] == "train"]
    assert len(train) == 35
    for c in CONDITIONS:
        assert abs((train["weather"] == c).sum() - 0.2 * 35) <= 1
    assert set(meta.loc[meta["split"] != "train", "weather"]) == {"none"}
    assert report.images == (meta["weather"] != "none").sum() == 28
    after = digest_tree(dataset)
    # Originals (tiles, patches) untouched; one new image per augmented sample, beside it.
    for rel, digest in before.items():
        if rel.endswith(".jpg"):
            assert after[rel] == digest, rel
    new = sorted(set(after) - set(before))
    assert len(new) == 28
    augmented = meta[meta["weather"] != "none"]
    assert sorted(augmented["weather_path"]) == new
    for _, row in augmented.iterrows():
        assert row["weather_path"] == row["sat_path"].replace(".jpg", f".{row['weather']}.jpg")
        params = json.loads(row["weather_params"])
        assert list(params) == [t.name for t in SPECS[row["weather"]].transforms]
        record = json.loads((dataset / row["json_path"]).read_text())
        assert record["weather"]["condition"] == row["weather"]
        assert record["weather"]["params"] == params
        assert record["weather"]["image_path"] == row["weather_path"]
        assert record["weather"]["seed"] == weather_seed(5, row["sample_id"])
    # Each sample has at most one augmented image.
    stems = [Path(p).name.split(".")[0] for p in new]
    assert len(stems) == len(set(stems))
    none = meta[meta["weather"] == "none"].iloc[0]
    assert json.loads((dataset / none["json_path"]).read_text())["weather"]["condition"] == "none"
    assert pd.isna(none["weather_path"]) and pd.isna(none["weather_params"])
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert manifest["augment"]["seed"] == 5
    assert manifest["augment"]["paper"]["counts"] == {
        "illumination": 7, "fog": 7, "rain": 7, "snow": 7, "none": 22,
    }  # fmt: skip
    on_disk = digest_tree(dataset)
    del on_disk["manifest.json"]
    assert {k: v["sha256"] for k, v in manifest["files"].items()} == on_disk


def test_paper_protocol_is_order_and_worker_independent(dataset: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    shutil.copytree(dataset, other)
    meta = read_table(other / "metadata.csv")
    with staged(other) as stage:  # same samples, rows in reverse order
        stage.write_text("metadata.csv", table_to_csv(meta.iloc[::-1]))
    augment_dataset(dataset, workers=1)
    augment_dataset(other, workers=2)
    a = read_table(dataset / "metadata.csv").set_index("sample_id")
    b = read_table(other / "metadata.csv").set_index("sample_id").loc[a.index]
    assert a["weather"].tolist() == b["weather"].tolist()
    assert a["weather_params"].fillna("").tolist() == b["weather_params"].fillna("").tolist()
    da, db = digest_tree(dataset), digest_tree(other)
    images = [k for k in da if k.endswith(".jpg") or (k.endswith(".json") and k != "manifest.json")]
    assert {k: da[k] for k in images} == {k: db[k] for k in images}


def test_rerun_is_byte_identical_and_drops_stale_images(dataset: Path) -> None:
    augment_dataset(dataset)
    first = digest_tree(dataset)
    augment_dataset(dataset)
    assert digest_tree(dataset) == first
    augment_dataset(dataset, fraction=0.1)
    meta = read_table(dataset / "metadata.csv")
    listed = set(json.loads((dataset / "manifest.json").read_text())["files"])
    on_disk = {str(p.relative_to(dataset)) for p in dataset.rglob("*.*.jpg")}
    assert on_disk == set(meta["weather_path"].dropna())
    assert on_disk <= listed
    stale = {k for k in first if k.endswith(".jpg") and k.count(".") == 2} - on_disk
    assert stale
    assert not stale & listed
    assert not any((dataset / k).exists() for k in stale)


def test_small_images(tmp_path: Path) -> None:
    root = make_dataset(tmp_path, per_block=20, patch_size=64)
    augment_dataset(root, split="all")
    meta = read_table(root / "metadata.csv")
    assert (meta["weather"] != "none").sum() == 16
    img = cv2.imread(str(root / meta.loc[meta["weather"] == "rain", "weather_path"].iloc[0]))
    assert img.shape == (64, 64, 3)


# ------------------------------------------------------------------- test variants
@pytest.mark.parametrize("condition", ["rain", "mixed", "normal"])
def test_evaluation_variant(dataset: Path, condition: str) -> None:
    meta_bytes = (dataset / "metadata.csv").read_bytes()
    report = augment_dataset(dataset, condition=condition, split="test")
    assert report.table == f"weather/{condition}/metadata.csv"
    assert (dataset / "metadata.csv").read_bytes() == meta_bytes
    variant = read_table(dataset / report.table)
    assert len(variant) == 5 and set(variant["split"]) == {"test"}
    for _, row in variant.iterrows():
        assert (dataset / row["target_path"]).is_file()
        if condition == "normal":
            assert row["weather"] == "none" and row["target_path"] == row["sat_path"]
        else:
            assert row["weather"] in CONDITIONS
            assert row["target_path"] == row["weather_path"]
            assert row["target_path"].endswith(f".{row['weather']}.jpg")
            if condition != "mixed":
                assert row["weather"] == condition
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert manifest["augment"]["variants"][condition]["counts"]["none"] == (
        5 if condition == "normal" else 0
    )


def test_variant_images_match_the_training_images(dataset: Path) -> None:
    # A sample's rain image depends on its id and the seed only, whichever run made it.
    augment_dataset(dataset, split="all")
    meta = read_table(dataset / "metadata.csv")
    rain = meta[meta["weather"] == "rain"]
    first = {p: (dataset / p).read_bytes() for p in rain["weather_path"]}
    augment_dataset(dataset, condition="rain", split="all")
    assert all((dataset / p).read_bytes() == data for p, data in first.items())


# ---------------------------------------------------------------------------- CLI
def test_cli_paper_protocol_and_variant(dataset: Path) -> None:
    result = invoke("augment", dataset)
    assert result.exit_code == 0, result.output
    assert "illumination 7" in " ".join(result.output.split())
    result = invoke("augment", dataset, "--condition", "fog", "--split", "test")
    assert result.exit_code == 0, result.output
    assert (dataset / "weather/fog/metadata.csv").is_file()


def test_cli_missing_split_column_is_one_line(plain: Path) -> None:
    result = invoke("augment", plain)
    assert result.exit_code == 1
    assert len(result.output.strip().splitlines()) == 1
    assert "no 'split' column" in result.output and "bearing-data split" in result.output
    assert invoke("augment", plain, "--split", "all").exit_code == 0


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (["--condition", "gif"], 2, "not a weather condition"),
        (["--view", "uav", "--split", "all"], 1, "no 'uav_path' column"),
        (["--view", "side", "--split", "all"], 2, "unknown view"),
        (["--fraction", "0.3", "--split", "all"], 2, "--fraction 0.3"),
        (["--split", "excluded"], 1, "no samples in split 'excluded'"),
        (["--split", "holdout"], 2, "--split 'holdout' is not a split"),
        (["--workers", "-1"], 2, "--workers is -1"),
    ],
)
def test_cli_bad_usage_is_one_line(dataset: Path, args: list[str], code: int, text: str) -> None:
    result = invoke("augment", dataset, *args)
    assert result.exit_code == code, result.output
    assert len(result.output.strip().splitlines()) == 1
    assert text in result.output


def test_cli_refuses_a_second_seed(dataset: Path) -> None:
    assert invoke("augment", dataset).exit_code == 0
    result = invoke("augment", dataset, "--seed", "6", "--condition", "rain")
    assert result.exit_code == 2 and "augmented with seed 5" in result.output
    assert invoke("augment", dataset, "--seed", "5", "--condition", "rain").exit_code == 0


def test_preview_weather_sheet(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "weather.png"
    result = invoke("preview", dataset, "--weather", "--out", out)
    assert result.exit_code == 0, result.output
    sheet = cv2.imread(str(out))
    assert sheet.shape[1] == 5 * 256 + 4 * 8 and sheet.shape[0] == 256 + 36
    # The panels are what augment writes (before JPEG): the rain panel matches.
    augment_dataset(dataset, condition="rain", split="all")
    row = read_table(dataset / "weather/rain/metadata.csv").iloc[0]
    written = cv2.imread(str(dataset / row["target_path"])).astype(int)
    panel = sheet[36:, 3 * (256 + 8) : 3 * (256 + 8) + 256].astype(int)
    assert np.abs(written - panel).mean() < 3
    bad = invoke("preview", dataset, "--weather", "--sample", "nope", "--out", out)
    assert bad.exit_code == 1 and "no sample 'nope'" in bad.output


@pytest.mark.parametrize("workers", [1, 2])
def test_unreadable_image_is_one_line_and_changes_nothing(dataset: Path, workers: int) -> None:
    meta = read_table(dataset / "metadata.csv")
    for rel in meta["sat_path"]:
        (dataset / rel).write_bytes(b"not a jpeg")
    before = digest_tree(dataset)
    result = invoke("augment", dataset, "--split", "all", "--workers", workers)
    assert result.exit_code == 1, result.output
    assert len(result.output.strip().splitlines()) == 1
    assert "cannot read image" in result.output
    assert digest_tree(dataset) == before


def test_uav_view_augments_only_samples_with_a_view(tmp_path: Path) -> None:
    recipe = parse_recipe(
        {
            "name": "aug-uav",
            "seed": 5,
            "sampling": {"per_block": 20},
            "uav": {"tilt_deg": [0, 20], "per_block": 10},
            "cities": [{"id": "a1bc", "synthetic": {"seed": 2, "size": 512}}],
        },
        tmp_path,
    )
    root = tmp_path / "ds"
    build(recipe, root)
    add_split(root)
    report = augment_dataset(root, view="uav", split="train", fraction=0.2)
    meta = read_table(root / "metadata.csv")
    with_view = meta["uav_path"].fillna("").astype(str) != ""
    augmented = meta["weather_path"].fillna("").astype(str) != ""
    assert report.images == int(augmented.sum()) > 0
    assert not (augmented & ~with_view).any()
    assert all(p.startswith("uav/") for p in meta.loc[augmented, "weather_path"])
    assert all((root / p).is_file() for p in meta.loc[augmented, "weather_path"])
