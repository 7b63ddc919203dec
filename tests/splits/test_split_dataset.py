"""The ``split`` command on a small built dataset: leakage, files, manifest, errors."""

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

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.errors import DatasetError
from bearing_data.geometry import patch_corners
from bearing_data.recipes import parse_recipe
from bearing_data.splits import (
    SPLIT_VALUES,
    Ratios,
    split_dataset,
)

R721 = Ratios(0.7, 0.2, 0.1)

R721 = Ratios(0.7, 0.2, 0.1)


def digest_tree(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two synthetic cities at 64 px tiles and patches: 15 x 15 and 7 x 7 blocks, 3 per block
    (the default geometry scaled by 1/4, so the required buffer is 2 blocks as at 256 px)."""
    recipe = parse_recipe(
        {
            "name": "split-test",
            "seed": 9,
            "grid": {"tile_size": 64},
            "sampling": {"per_block": 3, "patch_size": 64},
            "cities": [
                {"id": "t1bc", "synthetic": {"seed": 3, "size": 1024}},
                {"id": "t2bc", "synthetic": {"seed": 4, "size": 512}},
            ],
        },
        tmp_path_factory.mktemp("recipe"),
    )
    root = tmp_path_factory.mktemp("built") / "ds"
    build(recipe, root)
    return root


@pytest.fixture
def dataset(built: Path, tmp_path: Path) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(built, root)
    return root


def invoke(*args: object) -> Any:
    return CliRunner().invoke(app, [str(a) for a in args])


def ok(*args: object) -> Any:
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    return result


def polygon_overlap(meta: pd.DataFrame, a: str, b: str) -> int:
    """How many samples of split a overlap some sample of split b, by polygon clipping."""
    pa, pb = meta[meta.split == a], meta[meta.split == b]
    hits = 0
    for _, qa in pa.iterrows():
        same = pb[(pb.city_id == qa.city_id) & ((pb.u - qa.u) ** 2 + (pb.v - qa.v) ** 2 < 200**2)]
        poly = patch_corners(qa.u, qa.v, qa.patch_size, qa.heading_deg).astype(np.float32)
        for _, qb in same.iterrows():
            other = patch_corners(qb.u, qb.v, qb.patch_size, qb.heading_deg).astype(np.float32)
            area, _ = cv2.intersectConvexConvex(poly.reshape(-1, 1, 2), other.reshape(-1, 1, 2))
            if area > 0:
                hits += 1
                break
    return hits


def shared_tiles(meta: pd.DataFrame, a: str, b: str) -> int:
    cols = ["p1_path", "p2_path", "p3_path", "p4_path"]
    ref = set(meta.loc[meta.split == b, cols].to_numpy().ravel())
    return int(meta.loc[meta.split == a, cols].isin(ref).any(axis=1).sum())


def test_region_with_buffer_has_zero_leakage(dataset: Path) -> None:
    before = (dataset / "metadata.csv").read_text()
    result = ok("split", dataset, "--strategy", "region", "--cell", 2)
    assert "leakage" in result.output
    meta = pd.read_csv(dataset / "metadata.csv", dtype={"city_id": str})
    assert set(meta.split) == {"train", "val", "test", "excluded"}
    assert (meta.split == "train").sum() > 0.2 * len(meta)
    leakage = json.loads((dataset / "splits" / "leakage.json").read_text())
    report = leakage["leakage"]
    for q, r in (("val", "train"), ("test", "train"), ("test", "val")):
        assert report[f"{q}_vs_{r}"]["footprint_overlap"] == 0
        assert report[f"{q}_vs_{r}"]["shared_tile"] == 0
        assert report[f"{q}_vs_{r}"]["samples"] == (meta.split == q).sum() > 0
        # independently: polygon clipping over every pair, tile sets from the CSV
        assert polygon_overlap(meta, q, r) == 0
        assert shared_tiles(meta, q, r) == 0
    excluded = int((meta.split == "excluded").sum())
    assert leakage["cost"] == {
        "samples": len(meta), "excluded": excluded, "excluded_share": excluded / len(meta),
    }  # fmt: skip
    assert f"{excluded:,} of {len(meta):,} samples" in " ".join(result.output.split())
    assert leakage["val_test_buffer"] is True
    # the other columns are untouched, byte for byte
    text = (dataset / "metadata.csv").read_text()
    assert [line.rsplit(",", 1)[0] for line in text.splitlines()] == before.splitlines()


def test_no_val_test_buffer_lets_val_and_test_touch(dataset: Path) -> None:
    ok("split", dataset, "--strategy", "region", "--cell", 2, "--no-val-test-buffer")
    section = json.loads((dataset / "manifest.json").read_text())["split"]
    assert section["val_test_buffer"] is False
    leak = section["leakage"]
    meta = pd.read_csv(dataset / "metadata.csv", dtype={"city_id": str})
    assert leak["test_vs_train"]["footprint_overlap"] == leak["val_vs_train"]["shared_tile"] == 0
    assert polygon_overlap(meta, "test", "val") == leak["test_vs_val"]["footprint_overlap"] > 0


def test_buffer_one_leaks_footprints_but_no_tiles(dataset: Path) -> None:
    result = ok("split", dataset, "--strategy", "region", "--cell", 2, "--buffer", 1)
    assert "below 2" in " ".join(result.output.split())
    manifest = json.loads((dataset / "manifest.json").read_text())["split"]
    assert (manifest["buffer"], manifest["buffer_required"]) == (1, 2)
    leak = manifest["leakage"]
    assert leak["test_vs_train"]["shared_tile"] == leak["val_vs_train"]["shared_tile"] == 0
    meta = pd.read_csv(dataset / "metadata.csv", dtype={"city_id": str})
    for q in ("val", "test"):
        assert polygon_overlap(meta, q, "train") == leak[f"{q}_vs_train"]["footprint_overlap"]
    assert leak["val_vs_train"]["footprint_overlap"] + leak["test_vs_train"]["footprint_overlap"]


def test_random_split_leaks(dataset: Path) -> None:
    ok("split", dataset)
    leak = json.loads((dataset / "manifest.json").read_text())["split"]["leakage"]
    assert leak["test_vs_train"]["footprint_overlap_share"] > 0.5
    assert leak["val_vs_train"]["footprint_overlap_share"] > 0.5
    meta = pd.read_csv(dataset / "metadata.csv", dtype={"city_id": str})
    assert polygon_overlap(meta, "test", "train") == leak["test_vs_train"]["footprint_overlap"]
    assert shared_tiles(meta, "test", "train") == leak["test_vs_train"]["shared_tile"]


def test_split_files_manifest_and_rerun(dataset: Path) -> None:
    ok("split", dataset, "--strategy", "region", "--cell", 3)
    meta = pd.read_csv(dataset / "metadata.csv", dtype=str, keep_default_na=False)
    assert list(meta.columns)[-1] == "split"
    for name in ("train", "val", "test"):
        part = pd.read_csv(dataset / "splits" / f"{name}.csv", dtype=str, keep_default_na=False)
        assert list(part.columns) == list(meta.columns)
        want = meta[meta.split == name].reset_index(drop=True)
        pd.testing.assert_frame_equal(part, want)
    manifest = json.loads((dataset / "manifest.json").read_text())
    section = manifest["split"]
    assert section["strategy"] == "region" and section["seed"] == 9  # the root seed
    assert (section["cell"], section["buffer"], section["ratios"]) == (3, 2, [0.7, 0.2, 0.1])
    assert section["counts"] == {k: int((meta.split == k).sum()) for k in SPLIT_VALUES}
    leakage = json.loads((dataset / "splits" / "leakage.json").read_text())
    assert leakage["leakage"] == section["leakage"]
    on_disk = digest_tree(dataset)
    del on_disk["manifest.json"]
    assert {k: v["sha256"] for k, v in manifest["files"].items()} == on_disk

    ok("split", dataset, "--strategy", "random", "--seed", 5)
    again = pd.read_csv(dataset / "metadata.csv", dtype=str, keep_default_na=False)
    assert list(again.columns) == list(meta.columns)  # replaced, not duplicated
    assert set(again.split) == {"train", "val", "test"}
    section = json.loads((dataset / "manifest.json").read_text())["split"]
    assert (section["strategy"], section["seed"], section["cell"], section["buffer"]) == (
        "random", 5, None, None,
    )  # fmt: skip
    assert section["counts"]["excluded"] == 0
    n = len(again)
    assert section["counts"]["test"] == round(0.1 * n)
    assert sorted(p.name for p in (dataset / "splits").iterdir()) == [
        "leakage.json", "test.csv", "train.csv", "val.csv",
    ]  # fmt: skip
    first = (dataset / "metadata.csv").read_bytes()
    ok("split", dataset, "--strategy", "random", "--seed", 5)
    assert (dataset / "metadata.csv").read_bytes() == first  # deterministic
    ok("split", dataset, "--strategy", "random", "--seed", 6)
    assert (dataset / "metadata.csv").read_bytes() != first


def test_city_split_command(dataset: Path) -> None:
    result = ok(
        "split", dataset, "--strategy", "city", "--test-city", "t2bc", "--ratios", "0.8,0.2,0"
    )
    assert "test city t2bc" in result.output
    test = pd.read_csv(dataset / "splits" / "test.csv", dtype={"city_id": str})
    assert set(test.city_id) == {"t2bc"} and len(test) == 49 * 3
    train = pd.read_csv(dataset / "splits" / "train.csv", dtype={"city_id": str})
    val = pd.read_csv(dataset / "splits" / "val.csv", dtype={"city_id": str})
    assert set(train.city_id) == set(val.city_id) == {"t1bc"}
    leak = json.loads((dataset / "manifest.json").read_text())["split"]["leakage"]
    assert leak["test_vs_train"]["footprint_overlap"] == leak["test_vs_train"]["shared_tile"] == 0


def test_block_split_command(dataset: Path, block_labels: Any) -> None:
    ok("split", dataset, "--strategy", "block", "--ratios", "0.6,0.2,0.2")
    meta = pd.read_csv(dataset / "metadata.csv", dtype={"city_id": str})
    block_labels(meta, meta.split)
    leak = json.loads((dataset / "manifest.json").read_text())["split"]["leakage"]
    assert leak["test_vs_train"]["shared_tile_share"] > 0.5  # neighbouring blocks share tiles


@pytest.mark.parametrize(
    ("args", "needle", "code"),
    [
        (["--ratios", "0.7,0.2,0.2"], "sum to 1.1, not 1", 2),
        (["--ratios", "0.9,0.1,0"], "test no share", 2),
        (["--strategy", "nearest"], "--strategy 'nearest' is unknown", 2),
        (["--cell", "2"], "--cell applies only to --strategy region", 2),
        (["--strategy", "city"], "needs --test-city", 2),
        (["--strategy", "city", "--test-city", "xx"], "--test-city 'xx' is not a city", 2),
        (["--strategy", "region", "--cell", "15"], "cannot be shared out", 2),
        (["--strategy", "region", "--cell", "0"], "--cell is 0", 2),
        (["--seed", "-1"], "--seed is -1", 2),
    ],
)
def test_split_errors_are_one_line(dataset: Path, args: list[str], needle: str, code: int) -> None:
    before = digest_tree(dataset)
    result = invoke("split", dataset, *args)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    assert needle in lines[0]
    assert result.exit_code == code
    assert digest_tree(dataset) == before


def test_split_of_a_missing_dataset(tmp_path: Path) -> None:
    result = invoke("split", tmp_path / "nothing")
    assert result.exit_code == 1 and "not a bearing-data dataset" in result.output
    with pytest.raises(DatasetError):
        split_dataset(tmp_path)
