"""The leakage report on known footprints."""

from __future__ import annotations

from typing import Any

import pandas as pd

from bearing_data.splits import (
    Ratios,
    leakage_report,
)

R721 = Ratios(0.7, 0.2, 0.1)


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
