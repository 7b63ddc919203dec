"""Splits: each strategy on hand-made tables, the overlap test against polygon clipping, the
leakage report on known footprints, and the ``split`` command on a small built dataset."""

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
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import patch_corners
from bearing_data.recipes import parse_recipe
from bearing_data.seeds import split_rng
from bearing_data.splits import (
    SPLIT_VALUES,
    Footprints,
    Ratios,
    assign_blocks,
    assign_cities,
    assign_random,
    assign_regions,
    check_ratios,
    leakage_report,
    overlaps_any,
    parse_ratios,
    required_buffer,
    split_dataset,
    squares_overlap,
)

R721 = Ratios(0.7, 0.2, 0.1)


def grid_table(
    nx: int, ny: int, per_block: int = 4, city: str = "c1", tile: float = 256, seed: int = 0
) -> pd.DataFrame:
    """Samples of an nx x ny block grid, uniformly in each block's sampling area."""
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    for by in range(ny):
        for bx in range(nx):
            for i in range(per_block):
                du, dv = rng.uniform(-tile / 2, tile / 2, 2)
                rows.append({
                    "city_id": city, "block_x": bx, "block_y": by, "sample_index": i,
                    "u": tile * (bx + 1) + du, "v": tile * (by + 1) + dv,
                    "heading_deg": rng.uniform(0, 360), "patch_size": tile,
                    **{f"p{k + 1}_path": f"{city}_r{by + dr:02d}_c{bx + dc:02d}"
                       for k, (dr, dc) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1)))},
                })  # fmt: skip
    return pd.DataFrame(rows)


def block_labels(table: pd.DataFrame, labels: pd.Series) -> dict[tuple[str, int, int], str]:
    per_block = labels.groupby([table["city_id"], table["block_x"], table["block_y"]]).unique()
    assert per_block.map(len).eq(1).all(), "a block was split"
    return {(str(k[0]), int(k[1]), int(k[2])): v[0] for k, v in per_block.items()}  # type: ignore[index]


# ------------------------------------------------------------------------------ ratios
def test_parse_ratios() -> None:
    assert parse_ratios("0.7,0.2,0.1") == R721
    assert parse_ratios(" 0.85, 0.05 ,0.10") == Ratios(0.85, 0.05, 0.1)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("0.7,0.3", "not three numbers"),
        ("a,b,c", "not three numbers"),
        ("0.7,0.2,0.2", "sum to 1.1, not 1"),
        ("1.2,-0.3,0.1", "negative"),
        ("0,0.5,0.5", "train no share"),
        ("0.7,nan,0.3", "non-finite"),
    ],
)
def test_impossible_ratios_are_one_line_errors(text: str, needle: str) -> None:
    with pytest.raises(ParameterError, match=needle) as info:
        parse_ratios(text)
    assert "\n" not in str(info.value)
    assert info.value.exit_code == 2


def test_only_some_strategies_need_a_test_share() -> None:
    assert parse_ratios("0.8,0.2,0") == Ratios(0.8, 0.2, 0.0)
    assert check_ratios([0.8, 0.2, 0.0], "city") == Ratios(0.8, 0.2, 0.0)
    for strategy in ("random", "block", "region"):
        with pytest.raises(ParameterError, match=f"test no share, which --strategy {strategy}"):
            check_ratios([0.8, 0.2, 0.0], strategy)


# ------------------------------------------------------------------------------ strategies
def test_random_exact_counts_and_seeded() -> None:
    table = grid_table(5, 5, per_block=4)  # 100 samples
    a = assign_random(table, R721, split_rng(1, "random"))
    assert a.value_counts().to_dict() == {"train": 70, "val": 20, "test": 10}
    assert a.index.equals(table.index)
    assert a.equals(assign_random(table, R721, split_rng(1, "random")))
    assert not a.equals(assign_random(table, R721, split_rng(2, "random")))
    odd = assign_random(grid_table(1, 1, per_block=7), R721, split_rng(0, "random"))
    assert odd.value_counts().to_dict() == {"train": 5, "val": 1, "test": 1}


def test_random_too_few_samples() -> None:
    with pytest.raises(ParameterError, match="2 sample"):
        assign_random(grid_table(1, 1, per_block=2), R721, split_rng(0, "random"))


def test_block_assigns_whole_blocks_at_the_ratios() -> None:
    table = grid_table(10, 1, per_block=10)
    labels = assign_blocks(table, R721, split_rng(3, "block"))
    per_block = block_labels(table, labels)
    assert sorted(per_block.values()).count("train") == 7
    assert list(per_block.values()).count("val") == 2
    assert list(per_block.values()).count("test") == 1
    assert labels.value_counts().to_dict() == {"train": 70, "val": 20, "test": 10}


def test_block_needs_a_block_per_split() -> None:
    with pytest.raises(ParameterError, match="2 block"):
        assign_blocks(grid_table(2, 1), R721, split_rng(0, "block"))
    labels = assign_blocks(grid_table(2, 1), Ratios(0.5, 0.0, 0.5), split_rng(0, "block"))
    assert sorted(labels.unique()) == ["test", "train"]


def chebyshev_near(a: tuple[int, int], b: tuple[int, int], k: int) -> bool:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1])) <= k


@pytest.mark.parametrize(("cell", "buffer"), [(2, 1), (3, 2), (2, 0)])
def test_region_cells_and_buffer(cell: int, buffer: int) -> None:
    table = pd.concat([grid_table(12, 12, 2), grid_table(9, 9, 2, city="c2", seed=1)])
    table = table.reset_index(drop=True)
    labels = assign_regions(table, R721, split_rng(5, "region"), cell, buffer)
    per_block = block_labels(table, labels)
    held = {k for k, v in per_block.items() if v in ("val", "test")}
    for key, label in per_block.items():
        near = any(h[0] == key[0] and chebyshev_near(h[1:], key[1:], buffer) for h in held)
        if label == "train":
            assert not near, key
        if label == "excluded":  # exactly the train blocks of the buffer ring
            assert near, key
    # a cell is one split (apart from buffer exclusions of train cells)
    cells: dict[tuple[str, int, int], set[str]] = {}
    for (city, bx, by), label in per_block.items():
        cells.setdefault((city, bx // cell, by // cell), set()).add(label)
    assert all(len(s - {"excluded"}) <= 1 for s in cells.values())
    assert not any("excluded" in s and s & {"val", "test"} for s in cells.values())
    counts = labels.value_counts()
    assert counts["train"] > 0 and counts["val"] > 0 and counts["test"] > 0
    assert ("excluded" in counts) == (buffer > 0)


def test_region_test_and_val_are_closest_to_their_shares() -> None:
    # 6x6 blocks, cell 2: nine cells of 4 blocks; test 10% of 36 blocks -> 1 cell, val 20% -> 2
    table = grid_table(6, 6, per_block=1)
    labels = assign_regions(table, R721, split_rng(0, "region"), 2, 0)
    assert labels.value_counts().to_dict() == {"train": 24, "val": 8, "test": 4}


def test_region_errors() -> None:
    with pytest.raises(ParameterError, match="1 cell"):
        assign_regions(grid_table(2, 2), R721, split_rng(0, "region"), 2, 1)
    with pytest.raises(ParameterError, match="leaves no train samples"):
        assign_regions(grid_table(3, 3), R721, split_rng(0, "region"), 1, 2)


def test_city_strategy() -> None:
    table = pd.concat(
        [grid_table(4, 4, 2, city=c, seed=i) for i, c in enumerate(("34bc", "36bc", "38bc"))]
    ).reset_index(drop=True)
    rng = split_rng(0, "city")
    labels = assign_cities(table, R721, rng, "38bc")
    assert (labels[table.city_id == "38bc"] == "test").all()
    rest = labels[table.city_id != "38bc"]
    assert set(rest) == {"train", "val"}
    per_block = block_labels(table, labels)
    assert sum(v == "val" for v in per_block.values()) == round(32 * 0.2 / 0.9)  # 7 blocks
    labels = assign_cities(table, R721, rng, "38bc", "34bc")
    assert labels.groupby(table.city_id).unique().map(list).to_dict() == {
        "34bc": ["val"], "36bc": ["train"], "38bc": ["test"],
    }  # fmt: skip
    no_val = assign_cities(table, Ratios(1.0, 0.0, 0.0), rng, "36bc")
    assert set(no_val) == {"train", "test"}


@pytest.mark.parametrize(
    ("cities", "test", "val", "needle"),
    [
        (["d1bc"], "d1bc", None, "needs at least two cities; the dataset has one (d1bc)"),
        (["a1", "b2"], "zz", None, "--test-city 'zz' is not a city"),
        (["a1", "b2"], "a1", "zz", "--val-city 'zz' is not a city"),
        (["a1", "b2"], "a1", "a1", "both 'a1'"),
        (["a1", "b2"], "a1", "b2", "leave no city for train"),
    ],
)
def test_city_errors(cities: list[str], test: str, val: str | None, needle: str) -> None:
    table = pd.concat([grid_table(2, 2, city=c) for c in cities]).reset_index(drop=True)
    with pytest.raises(ParameterError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        assign_cities(table, R721, split_rng(0, "city"), test, val)


# ------------------------------------------------------------------------------ geometry
def test_required_buffer_from_the_geometry() -> None:
    assert required_buffer() == 2  # (362 + 256) / 256 -> blocks 3 apart
    assert required_buffer(256, 1, None, 128) == 1  # (181 + 256) / 256 -> 2 apart
    assert required_buffer(64, 1, None, 64) == 2  # scale-free
    assert required_buffer(256, 2, None, 256) == 1  # 512 px steps; no shared tiles at k=1
    assert required_buffer(256, 1, 32.0, 64) == 1  # shared tiles still need one block


def pair(u1: float, v1: float, h1: float, u2: float, v2: float, h2: float, s: float = 256) -> bool:
    a = Footprints.from_arrays([u1], [v1], [h1], s)
    b = Footprints.from_arrays([u2], [v2], [h2], s)
    return bool(squares_overlap(a, b)[0])


def test_squares_overlap_hand_made() -> None:
    r = 128 * np.sqrt(2)
    assert pair(0, 0, 0, 255.9, 0, 0)  # axis-aligned, overlapping by 0.1 px
    assert not pair(0, 0, 0, 256, 0, 0)  # touching edges: no area
    assert not pair(0, 0, 0, 257, 100, 0)  # bounding circles meet, separated along x
    assert pair(0, 0, 45, 2 * r - 0.5, 0, 45)  # diamonds tip to tip
    assert not pair(0, 0, 45, 2 * r + 0.5, 0, 45)
    assert pair(0, 0, 0, 128 + r - 0.5, 0, 45)  # edge against a tip
    assert not pair(0, 0, 0, 128 + r + 0.5, 0, 45)
    assert not pair(0, 0, 45, 200, 200, 45)  # diamonds side by side along the diagonal
    assert pair(0, 0, 0, 255, 255, 0)  # corner overlap, axis-aligned
    assert pair(0, 0, 30, 0, 0, 75)  # same centre
    assert pair(0, 0, 0, 190, 0, 90, s=128) is False


def test_squares_overlap_agrees_with_polygon_clipping() -> None:
    rng = np.random.default_rng(7)
    n = 3000
    a = Footprints.from_arrays(
        rng.uniform(0, 600, n), rng.uniform(0, 600, n), rng.uniform(0, 360, n),
        rng.choice([64.0, 256.0], n),
    )  # fmt: skip
    b = Footprints.from_arrays(
        rng.uniform(0, 600, n), rng.uniform(0, 600, n), rng.uniform(0, 360, n),
        rng.choice([128.0, 256.0], n),
    )  # fmt: skip
    got = squares_overlap(a, b)
    ca = patch_corners(a.u, a.v, 2 * a.half, np.rad2deg(np.arctan2(a.sin, a.cos)))
    cb = patch_corners(b.u, b.v, 2 * b.half, np.rad2deg(np.arctan2(b.sin, b.cos)))
    checked = 0
    for i in range(n):
        area, _ = cv2.intersectConvexConvex(
            ca[i].astype(np.float32).reshape(-1, 1, 2), cb[i].astype(np.float32).reshape(-1, 1, 2)
        )
        if 0 < area < 0.5:  # too close to touching for float32 clipping to decide
            continue
        checked += 1
        assert got[i] == (area > 0), (i, area)
    assert checked > 0.99 * n
    assert 0.2 < got.mean() < 0.8


def test_overlaps_any_matches_brute_force() -> None:
    rng = np.random.default_rng(11)

    def random_set(n: int) -> Footprints:
        return Footprints.from_arrays(
            rng.uniform(-200, 2000, n), rng.uniform(-200, 2000, n), rng.uniform(0, 360, n),
            rng.choice([64.0, 256.0], n), rng.integers(0, 3, n),
        )  # fmt: skip

    q, r = random_set(400), random_set(300)
    got = overlaps_any(q, r, chunk=64)
    qg, rg = np.meshgrid(np.arange(len(q)), np.arange(len(r)), indexing="ij")
    qi, ri = qg.ravel(), rg.ravel()
    brute = squares_overlap(q.take(qi), r.take(ri)) & (q.city[qi] == r.city[ri])
    want = brute.reshape(len(q), len(r)).any(axis=1)
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < len(q)
    assert not overlaps_any(q, r.take(np.zeros(len(r), bool))).any()


def test_leakage_report_on_known_footprints() -> None:
    def row(city: str, u: float, v: float, h: float, tiles: str) -> dict[str, Any]:
        t = tiles.split()
        return {"city_id": city, "block_x": 0, "block_y": 0, "u": u, "v": v, "heading_deg": h,
                "patch_size": 256.0, "p1_path": t[0], "p2_path": t[1], "p3_path": t[2],
                "p4_path": t[3]}  # fmt: skip

    table = pd.DataFrame([
        row("a", 500, 500, 0, "a1 a2 a3 a4"),      # train 0
        row("a", 2000, 2000, 0, "a9 a8 a7 a6"),    # train 1
        row("a", 700, 450, 10, "a5 a6 b1 b2"),     # test: overlaps train 0, shares a6 (train 1)
        row("a", 500, 817, 45, "x1 x2 x3 x4"),     # test: diamond tip 8 px below train 0
        row("b", 500, 500, 0, "b5 b6 b7 b8"),      # test: train 0's place, but another city
        row("a", 2600, 2000, 0, "a9 c1 c2 c3"),    # test: far from everything, shares a9
        row("a", 500, 740, 0, "y1 y2 y3 y4"),      # val: overlaps train 0 and test 3
        row("a", 5000, 5000, 0, "z1 z2 z3 z4"),    # excluded: takes part in no pair
        row("a", 700, 520, 0, "a5 x1 y1 z1"),      # excluded, on top of test 2: ignored
    ])  # fmt: skip
    split = pd.Series(
        ["train", "train", "test", "test", "test", "test", "val", "excluded", "excluded"]
    )
    report = leakage_report(table, split)
    assert report["test_vs_train"] == {
        "samples": 4, "footprint_overlap": 1, "footprint_overlap_share": 0.25,
        "shared_tile": 2, "shared_tile_share": 0.5,
    }  # fmt: skip
    assert report["val_vs_train"] == {
        "samples": 1, "footprint_overlap": 1, "footprint_overlap_share": 1.0,
        "shared_tile": 0, "shared_tile_share": 0.0,
    }  # fmt: skip
    assert report["test_vs_val"]["footprint_overlap"] == 1  # test 3, 77 px from val
    assert report["test_vs_val"]["shared_tile"] == 0
    empty = leakage_report(table, split.replace("val", "excluded"))
    assert empty["val_vs_train"] == {
        "samples": 0, "footprint_overlap": 0, "footprint_overlap_share": None,
        "shared_tile": 0, "shared_tile_share": None,
    }  # fmt: skip


# ------------------------------------------------------------------------------ built dataset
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
    report = json.loads((dataset / "splits" / "leakage.json").read_text())["leakage"]
    for q in ("val", "test"):
        assert report[f"{q}_vs_train"]["footprint_overlap"] == 0
        assert report[f"{q}_vs_train"]["shared_tile"] == 0
        assert report[f"{q}_vs_train"]["samples"] == (meta.split == q).sum() > 0
        # independently: polygon clipping over every pair, tile sets from the CSV
        assert polygon_overlap(meta, q, "train") == 0
        assert shared_tiles(meta, q, "train") == 0
    # the other columns are untouched, byte for byte
    text = (dataset / "metadata.csv").read_text()
    assert [line.rsplit(",", 1)[0] for line in text.splitlines()] == before.splitlines()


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


def test_block_split_command(dataset: Path) -> None:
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
