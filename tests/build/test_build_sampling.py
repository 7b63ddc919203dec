"""Pose sampling: per-block seeds, order independence, labels consistent with the geometry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bearing_data.build.sampling import SampleContext, draw_poses, render_block
from bearing_data.geometry import BlockIndex, GridSpec, Window
from bearing_data.recipes import CameraSpec, OutputOptions, SamplingOptions
from bearing_data.seeds import block_seed
from bearing_data.sources.city import CityImage, NodataPolicy
from bearing_data.sources.georef import Georeference


def make_context(
    valid: np.ndarray | None = None, per_block: int = 40, seed: int = 5
) -> SampleContext:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (768, 768, 3), np.uint8)
    georef = Georeference.north_up_utm(768, 768, 0.25, (139.69, 35.67))
    city = CityImage("34bc", rgb, georef, valid, Path("memory"))
    grid = GridSpec(768, 768)
    tiles = {t.name("34bc"): f"tiles/34bc/{t.name('34bc')}.jpg" for t in grid.tiles()}
    return SampleContext(
        city=city,
        grid=grid,
        sampling=SamplingOptions(per_block=per_block),
        output=OutputOptions(),
        nodata=NodataPolicy(max_fraction=0.0, max_tries=30),
        camera=CameraSpec(),
        seed=seed,
        tile_paths=tiles,
    )


def test_block_seeds_differ_by_city_block_and_seed() -> None:
    b = BlockIndex(1, 2)
    draws = {
        key: np.random.default_rng(block_seed(*key)).random()
        for key in [(0, "34bc", b), (1, "34bc", b), (0, "36bc", b), (0, "34bc", BlockIndex(2, 1))]
    }
    assert len(set(draws.values())) == 4
    assert np.random.default_rng(block_seed(0, "34bc", b)).random() == draws[(0, "34bc", b)]


def test_poses_inside_sampling_area() -> None:
    win = Window(896, 1920, 256, 256)
    poses, dropped = draw_poses(win, 500, np.random.SeedSequence(1))
    assert dropped == 0 and len(poses) == 500
    for p in poses:
        assert win.contains(p.u, p.v) and 0 <= p.heading_deg < 360 and p.draws == 1
    us = np.array([p.u for p in poses])
    assert us.min() < 896 + 10 and us.max() > 896 + 246  # spread over the whole area


def test_redraws_are_deterministic_and_counted() -> None:
    win = Window(0, 0, 100, 100)
    reject_left = lambda u, v, h: u >= 50
    a, da = draw_poses(win, 50, np.random.SeedSequence(3), accept=reject_left, max_tries=40)
    b, db = draw_poses(win, 50, np.random.SeedSequence(3), accept=reject_left, max_tries=40)
    assert a == b and da == db == 0
    assert all(p.u >= 50 for p in a) and sum(p.draws - 1 for p in a) > 10
    none, dropped = draw_poses(win, 5, np.random.SeedSequence(3), accept=lambda u, v, h: False)
    assert none == [] and dropped == 5


def test_block_order_does_not_change_samples() -> None:
    ctx = make_context()
    blocks = ctx.grid.blocks()
    forward = {b: render_block(ctx, b).files for b in blocks}
    backward = {b: render_block(ctx, b).files for b in reversed(blocks)}
    assert forward == backward
    alone = render_block(ctx, blocks[-1])
    assert alone.files == forward[blocks[-1]]


def test_rows_and_json_agree_with_geometry() -> None:
    ctx = make_context()
    block = BlockIndex(1, 0)
    result = render_block(ctx, block)
    assert len(result.rows) == 40
    cx, cy = ctx.grid.block_center(block)
    files = dict(result.files)
    for row in result.rows:
        assert row["x_norm"] == pytest.approx((row["u"] - cx) / 128)
        assert row["y_norm"] == pytest.approx((row["v"] - cy) / 128)
        assert (row["x_uccs"], row["y_uccs"]) == (row["x_norm"], -row["y_norm"])
        assert row["theta"] == pytest.approx((360 - row["heading_deg"]) % 360)
        assert row["x_cosa"] == pytest.approx(math.cos(math.radians(row["theta"])))
        assert row["y_sina"] == pytest.approx(math.sin(math.radians(row["theta"])))
        assert -1 <= row["x_norm"] <= 1 and -1 <= row["y_norm"] <= 1
        # Away from the tile borders, the nearest tile (same quadrant) overlaps the most.
        quadrant = (row["x_norm"] > 0) + 2 * (row["y_norm"] > 0)
        ious = [row[f"iou_p{k}"] for k in range(1, 5)]
        if min(abs(row["x_norm"]), abs(row["y_norm"])) > 0.3:
            assert int(np.argmax(ious)) == quadrant
        record = json.loads(files[row["json_path"]])
        assert record["sample_id"] == row["sample_id"]
        assert record["center_px"] == [row["u"], row["v"]]
        assert record["tiles"]["p1"] == row["p1_path"]
        assert record["patch_size_m"] == pytest.approx(64.0, rel=1e-3)
        lon, lat = ctx.city.georef.pixel_to_lonlat(row["u"], row["v"])
        assert (row["lon"], row["lat"]) == (float(lon), float(lat))
        assert row["true_heading_deg"] == pytest.approx(
            (row["heading_deg"] + record["meridian_convergence_deg"]) % 360
        )


def test_nodata_footprints_are_redrawn() -> None:
    valid = np.ones((768, 768), bool)
    valid[:, :150] = False
    ctx = make_context(valid=valid, per_block=20)
    result = render_block(ctx, BlockIndex(0, 0))
    assert result.redraws > 0
    assert all(r["nodata_fraction"] == 0.0 for r in result.rows)
    assert len(result.rows) + result.dropped == 20
