"""Split options and strategies on hand-made tables: ratios, random, block, region, city."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest

from bearing_data.errors import ParameterError
from bearing_data.seeds import split_rng
from bearing_data.splits import (
    Ratios,
    assign_blocks,
    assign_cities,
    assign_random,
    assign_regions,
    check_ratios,
    parse_ratios,
    required_buffer,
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


def test_block_assigns_whole_blocks_at_the_ratios(block_labels: Any) -> None:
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


@pytest.mark.parametrize(("cell", "buffer", "apart"), [(2, 1, True), (3, 2, True), (2, 0, True),
                                                    (2, 2, False), (3, 1, False)])  # fmt: skip
def test_region_cells_and_buffer(cell: int, buffer: int, apart: bool, block_labels: Any) -> None:
    table = pd.concat([grid_table(12, 12, 2), grid_table(9, 9, 2, city="c2", seed=1)])
    table = table.reset_index(drop=True)
    labels = assign_regions(table, R721, split_rng(5, "region"), cell, buffer, apart)
    per_block = block_labels(table, labels)
    kept = {k: v for k, v in per_block.items() if v != "excluded"}

    def close(a: tuple[str, int, int], b: tuple[str, int, int]) -> bool:
        return a[0] == b[0] and chebyshev_near(a[1:], b[1:], buffer)

    # brute force over every pair of kept blocks: two splits are never within the buffer
    # (val and test may touch only without apart)
    for a, la in kept.items():
        for b, lb in kept.items():
            touching = la != lb and close(a, b)
            if touching and (apart or {la, lb} != {"val", "test"}):
                raise AssertionError((a, la, b, lb))
    if not apart:
        assert any(
            la == "val" and lb == "test" and close(a, b)
            for a, la in kept.items() for b, lb in kept.items()
        )  # fmt: skip
    # every excluded block is near a held-out block of another cell's split, or (apart) a
    # held-out cell's block near the other split: never excluded for nothing
    held = {k: v for k, v in kept.items() if v in ("val", "test")}
    for key, label in per_block.items():
        if label == "excluded":
            assert any(close(h, key) for h in held), key
    cells: dict[tuple[str, int, int], set[str]] = {}
    for (city, bx, by), label in per_block.items():
        cells.setdefault((city, bx // cell, by // cell), set()).add(label)
    assert all(len(s - {"excluded"}) <= 1 for s in cells.values())  # a cell is one split
    counts = labels.value_counts()
    assert counts["train"] > 0 and counts["val"] > 0 and counts["test"] > 0
    assert ("excluded" in counts) == (buffer > 0)


@pytest.mark.parametrize("seed", [0, 42])
def test_region_every_pair_apart_on_the_90k_grid(seed: int) -> None:
    """4 cities of 15 x 15 blocks, cell 5, buffer 2 (the 90k layout): samples of different
    splits are further apart than two footprint half-diagonals (2 x 181 px), so no footprint
    can overlap, and no tile is shared; without apart val and test touch."""
    table = pd.concat(
        [grid_table(15, 15, 2, city=c, seed=i) for i, c in enumerate(("c1", "c2", "c3", "c4"))]
    ).reset_index(drop=True)
    tiles = [f"p{k}_path" for k in range(1, 5)]
    for apart in (True, False):
        labels = assign_regions(table, R721, split_rng(seed, "region"), 5, 2, apart)
        gaps = {}
        for a, b in (("val", "train"), ("test", "train"), ("test", "val")):
            pa, pb = table[labels == a], table[labels == b]
            assert len(pa) and len(pb)
            d = np.inf
            for city in set(pa.city_id) & set(pb.city_id):
                qa, qb = pa[pa.city_id == city], pb[pb.city_id == city]
                du = qa.u.to_numpy()[:, None] - qb.u.to_numpy()[None, :]
                dv = qa.v.to_numpy()[:, None] - qb.v.to_numpy()[None, :]
                d = min(d, float(np.hypot(du, dv).min()))
            shared = set(pa[tiles].to_numpy().ravel()) & set(pb[tiles].to_numpy().ravel())
            gaps[f"{a}_vs_{b}"] = (d > 2 * 256 / np.sqrt(2), not shared)
        assert gaps["val_vs_train"] == gaps["test_vs_train"] == (True, True)
        assert gaps["test_vs_val"] == ((True, True) if apart else (False, False))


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


def test_city_strategy(block_labels: Any) -> None:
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
