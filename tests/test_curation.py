"""Curation scores (texture density, near-duplicate groups) and ``score`` / ``curate``."""

from __future__ import annotations

import json
import random
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from bearing_data import layout
from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.curation import (
    curate_dataset,
    near_duplicate_groups,
    near_duplicate_pairs,
    patch_texture,
    score_dataset,
    texture_density,
)
from bearing_data.geometry import angle_difference
from bearing_data.io.tables import read_table
from bearing_data.recipes import parse_recipe
from bearing_data.validation import check_dataset

PER_BLOCK = 6


def invoke(*args: object) -> tuple[int, str]:
    result = CliRunner().invoke(app, [str(a) for a in args])
    return result.exit_code, result.output


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """A 768 px synthetic city: 3 x 3 tiles, 2 x 2 blocks, 6 poses each."""
    recipe = {
        "name": "curation",
        "seed": 5,
        "sampling": {"per_block": PER_BLOCK},
        "cities": [{"id": "c1bc", "synthetic": {"seed": 2, "size": 768}}],
    }
    root = tmp_path / "ds"
    build(parse_recipe(recipe, tmp_path, source="test"), root)
    return root


# ----------------------------------------------------------------------------- texture


def test_texture_is_zero_on_a_flat_patch_and_high_on_a_textured_one() -> None:
    flat = np.full((256, 256), 120, np.uint8)
    ramp = np.tile(np.arange(256, dtype=np.uint8), (256, 1))  # slope 1 grey level per pixel
    rng = np.random.default_rng(0)
    checker = ((np.indices((256, 256)).sum(0) // 8) % 2 * 200).astype(np.uint8)
    noisy = np.clip(120 + rng.normal(0, 25, (256, 256)), 0, 255).astype(np.uint8)
    assert texture_density(flat) == 0.0
    assert texture_density(ramp) == pytest.approx(1.0, abs=0.02)  # border pixels aside
    assert texture_density(checker) > 20 * texture_density(ramp)
    assert texture_density(noisy) > 10  # sigma 25 noise: about 13.5


def test_texture_of_encoded_patches() -> None:
    flat = np.full((256, 256, 3), 90, np.uint8)
    rng = np.random.default_rng(1)
    busy = cv2.resize(rng.integers(0, 255, (32, 32, 3), dtype=np.uint8), (256, 256))
    for ext in (".jpg", ".png"):
        ok_flat, flat_bytes = cv2.imencode(ext, flat)
        ok_busy, busy_bytes = cv2.imencode(ext, busy)
        assert ok_flat and ok_busy
        assert patch_texture(flat_bytes.tobytes()) < 0.1
        assert patch_texture(busy_bytes.tobytes()) > 5


# ----------------------------------------------------------------------------- near-duplicates


def poses(rows: list[tuple[str, int, int, float, float, float]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["city_id", "block_x", "block_y", "u", "v", "heading_deg"])


def test_dup_groups_on_hand_made_poses() -> None:
    table = poses([
        ("c1", 0, 0, 300.0, 300.0, 10.0),   # 0: A
        ("c1", 1, 0, 305.0, 300.0, 15.0),   # 1: B, near A, other block -> group 0
        ("c1", 1, 0, 310.0, 300.0, 200.0),  # 2: near, but heading 185 deg off -> -1
        ("c1", 0, 0, 302.0, 301.0, 11.0),   # 3: same block as A, but near B -> group 0
        ("c2", 1, 0, 300.0, 300.0, 10.0),   # 4: same pixel as A, other city -> -1
        ("c1", 2, 2, 900.0, 900.0, 0.0),    # 5: alone -> -1
        ("c1", 0, 1, 511.9, 100.0, 359.0),  # 6: cells apart, 8.1 px, headings 2 deg apart
        ("c1", 1, 1, 520.0, 100.0, 1.0),    # 7: -> group 1
        ("c1", 3, 3, 700.0, 700.0, 40.0),   # 8: 17 px from 9: too far -> -1
        ("c1", 4, 3, 717.0, 700.0, 40.0),   # 9
        ("c1", 0, 0, 299.0, 299.0, 9.0),    # 10: only near same-block samples and B -> 0
    ])  # fmt: skip
    groups = near_duplicate_groups(table)
    assert groups.tolist() == [0, 0, -1, 0, -1, -1, 1, 1, -1, -1, 0]
    blocks = list(zip(table["block_x"], table["block_y"], strict=True))
    i, j = near_duplicate_pairs(
        table["city_id"], blocks, table["u"], table["v"], table["heading_deg"]
    )
    first_group = [(a, b) for a, b in zip(i, j, strict=True) if a < 6 or b < 6]
    assert first_group == [(0, 1), (1, 3), (1, 10)]
    wider = near_duplicate_groups(table, distance=20.0, heading=5.0)
    assert wider[8] == wider[9] >= 0  # 17 px apart is within 20 px
    assert wider[0] == wider[1] >= 0  # heading 5 deg apart, inside the 5 deg tolerance


def test_dup_groups_agree_with_brute_force() -> None:
    rng = random.Random(3)
    rows = [
        (rng.choice(["a", "b"]), rng.randrange(3), rng.randrange(3), rng.uniform(0, 200),
         rng.uniform(0, 200), rng.uniform(0, 360))
        for _ in range(400)
    ]  # fmt: skip
    table = poses(rows)
    groups = near_duplicate_groups(table, distance=12.0, heading=30.0)
    parent = list(range(len(rows)))

    def find(x: int) -> int:
        while parent[x] != x:
            x = parent[x]
        return x

    paired = set()
    for a in range(len(rows)):
        for b in range(a + 1, len(rows)):
            ra, rb = rows[a], rows[b]
            near = np.hypot(ra[3] - rb[3], ra[4] - rb[4]) <= 12.0
            turn = angle_difference(ra[5], rb[5])
            if ra[0] == rb[0] and ra[1:3] != rb[1:3] and near and turn <= 30.0:
                parent[find(b)] = find(a)
                paired |= {a, b}
    assert paired and set(np.flatnonzero(groups >= 0)) == paired
    for a in paired:
        for b in paired:
            assert (find(a) == find(b)) == (groups[a] == groups[b])
    firsts = [int(np.flatnonzero(groups == g)[0]) for g in range(groups.max() + 1)]
    assert firsts == sorted(firsts)  # numbered in order of their first sample


def test_dup_parameters_must_make_sense() -> None:
    with pytest.raises(Exception, match="distance"):
        near_duplicate_pairs(["a"], [0], [0.0], [0.0], [0.0], distance=0.0)


# ----------------------------------------------------------------------------- score, curate


def test_score_writes_columns_and_keeps_the_dataset_valid(dataset: Path) -> None:
    code, output = invoke("score", dataset)
    assert code == 0, output
    meta = read_table(dataset / layout.METADATA)
    assert list(meta.columns[-2:]) == ["texture", "dup_group"]
    assert (meta["texture"] > 0).all() and (meta["dup_group"] >= -1).all()
    first = read_table(dataset / layout.METADATA)["sat_path"][0]
    data = (dataset / first).read_bytes()
    assert meta["texture"][0] == pytest.approx(patch_texture(data))
    manifest = json.loads((dataset / layout.MANIFEST).read_text())
    assert manifest["scores"]["dup_distance_px"] == 16.0
    assert "Sobel" in manifest["scores"]["texture"]
    assert check_dataset(dataset).ok


def test_curate_flags_then_drops(dataset: Path, tmp_path: Path) -> None:
    score_dataset(dataset)
    meta = read_table(dataset / layout.METADATA)
    cut = float(meta["texture"].median())
    low = int((meta["texture"] < cut).sum())
    assert 0 < low < len(meta)

    report_csv = tmp_path / "blocks.csv"
    code, output = invoke("curate", dataset, "--min-texture", cut, "--max-nodata", 0.5,
                          "--report", report_csv)  # fmt: skip
    assert code == 0, output
    flagged = read_table(dataset / layout.METADATA)
    assert len(flagged) == len(meta)
    assert (flagged["flag"].fillna("") == "low_texture").sum() == low
    blocks = pd.read_csv(report_csv)
    assert len(blocks) == 4 and blocks["samples"].sum() == len(meta)
    assert blocks["flagged"].sum() == low == blocks["low_texture"].sum()
    assert f"flagged {low} of {len(meta)}" in " ".join(output.split())
    assert check_dataset(dataset).ok

    dropped_csv = tmp_path / "new" / "dropped.csv"  # the library creates the folder
    result = curate_dataset(dataset, min_texture=cut, drop=True, report=dropped_csv)
    assert result.dropped == low
    # the library writes the block table with pandas' exact text
    assert result.report is not None
    assert result.report.read_text() == result.blocks.to_csv(index=False)
    kept = read_table(dataset / layout.METADATA)
    assert len(kept) == len(meta) - low and "flag" not in kept.columns
    assert (kept["texture"] >= cut).all()
    manifest = json.loads((dataset / layout.MANIFEST).read_text())
    assert manifest["counts"]["metadata"] == len(kept)
    assert manifest["cities"]["c1bc"]["samples"] == len(kept)
    report = check_dataset(dataset)
    assert report.ok, [f.message for f in report.findings]


def test_curate_flags_nodata(dataset: Path) -> None:
    meta = read_table(dataset / layout.METADATA)
    result = curate_dataset(dataset, max_nodata=-0.0)  # nothing has nodata in a synthetic city
    assert result.flagged == 0 and result.samples == len(meta)
    assert int(result.cities["samples"].sum()) == len(meta)


def test_curate_needs_scores_and_a_rule(dataset: Path) -> None:
    code, output = invoke("curate", dataset, "--min-texture", 3)
    assert code == 1 and "bearing-data score" in output
    code, output = invoke("curate", dataset)
    assert code == 2 and "--min-texture" in output
    code, output = invoke("curate", dataset, "--max-nodata", 2)
    assert code == 2
