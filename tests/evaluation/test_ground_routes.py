"""Routes on held-out ground: ``routes --split`` and ``benchmark`` keep every leg and every
step on the split's blocks, checked independently (brute-force nearest block centres)."""

from __future__ import annotations

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data.build import build
from bearing_data.evaluation import EvalDataset, run_benchmark
from bearing_data.evaluation.ground import split_ground
from bearing_data.evaluation.routes import generate_routes
from bearing_data.io.tables import table_to_csv
from bearing_data.recipes import parse_recipe
from bearing_data.splits import split_dataset

from .conftest import ok

TRAIN_CITY, TEST_CITY = "g1bc", "g2bc"


@pytest.fixture(scope="module")
def held_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two synthetic cities at 0.25 m/px (7 x 7 blocks each, 2 poses per block), split by
    city: g2bc is the test city."""
    recipe = parse_recipe(
        {
            "name": "ground-test",
            "seed": 3,
            "sampling": {"per_block": 2},
            "cities": [
                {"id": TRAIN_CITY, "synthetic": {"seed": 1, "size": 2048, "gsd": 0.25}},
                {"id": TEST_CITY, "synthetic": {"seed": 2, "size": 2048, "gsd": 0.25}},
            ],
        },
        tmp_path_factory.mktemp("recipe"),
    )
    root = tmp_path_factory.mktemp("ground") / "ds"
    build(recipe, root)
    split_dataset(root, strategy="city", test_city=TEST_CITY, ratios="0.8,0.2,0")
    return root


def blocks_of(meta: pd.DataFrame, split: str) -> set[tuple[str, int, int]]:
    rows = meta[meta["split"] == split]
    return set(zip(rows.city_id.astype(str), rows.block_x.astype(int), rows.block_y.astype(int),
                   strict=True))  # fmt: skip


def nearest_block(x: np.ndarray, y: np.ndarray, n: int = 7, tile: int = 256) -> np.ndarray:
    """Brute force: the index (bx, by) of the nearest of all n x n block centres."""
    cx, cy = np.meshgrid(tile * (np.arange(n) + 1.0), tile * (np.arange(n) + 1.0))
    d = (x[:, None] - cx.ravel()[None]) ** 2 + (y[:, None] - cy.ravel()[None]) ** 2
    k = d.argmin(axis=1)
    return np.column_stack([k % n, k // n])


def densified(xy: np.ndarray, spacing: float = 8.0) -> np.ndarray:
    pts = [xy[0]]
    for a, b in itertools.pairwise(xy):
        k = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing)))
        pts.extend(a + (b - a) * t for t in np.linspace(0, 1, k + 1)[1:])
    return np.array(pts)


def test_benchmark_routes_lie_on_the_test_city(held_out: Path, tmp_path: Path) -> None:
    """The default benchmark on a city hold-out: at least 20 routes, all on the test city;
    every step the perfect oracle flies uses a block of the test split."""
    meta = pd.read_csv(held_out / "metadata.csv", dtype={"city_id": str})
    test_blocks = blocks_of(meta, "test")
    report = run_benchmark(held_out, "test", methods=["oracle+noise"], out_dir=tmp_path / "b")
    assert len(report.routes) >= 20
    assert {r.city_id for r in report.routes} == {TEST_CITY}
    steps = pd.read_csv(tmp_path / "b" / "steps_oracle_noise.csv", dtype={"route_id": str})
    steps = steps[steps["event"] != "left-map"]
    assert len(steps) > 20 * 10
    used = set(zip([TEST_CITY] * len(steps), steps.block_x.astype(int), steps.block_y.astype(int),
                   strict=True))  # fmt: skip
    assert used <= test_blocks
    doc = json.loads((tmp_path / "b" / "benchmark.json").read_text())
    nav = doc["methods"][0]["navigation_intervals"]
    assert nav["cluster"] == "route" and nav["n_clusters"] == len(report.routes)
    assert "routes generated on the ground of split 'test'" in " ".join(doc["notes"])


def test_routes_on_partial_ground_stay_on_it(held_out: Path, tmp_path: Path) -> None:
    """A region-like split: only blocks with block_x >= 3 of the test city are test. Routes
    drawn with --split test keep every densified point, and every point 20 m (80 px) around
    it, on those blocks (nearest block centre by brute force), and flights follow."""
    root = tmp_path / "ds"
    shutil.copytree(held_out, root)
    meta = pd.read_csv(root / "metadata.csv", dtype={"city_id": str})
    east = (meta.city_id == TEST_CITY) & (meta.block_x >= 3)
    meta["split"] = np.where(east, "test", np.where(meta.city_id == TEST_CITY, "excluded",
                                                     "train"))  # fmt: skip
    (root / "metadata.csv").write_text(table_to_csv(meta))
    allowed = {(bx, by) for _, bx, by in blocks_of(meta, "test")}
    out = tmp_path / "r.geojson"
    ok("routes", root, "--split", "test", "--n", 4, "--min-length", 300, "--out", out)
    features = json.loads(out.read_text())["features"]
    assert len(features) == 4
    for f in features:
        assert f["properties"]["city_id"] == TEST_CITY
        pts = densified(np.array(f["properties"]["xy"]))
        for dx in (-80, 0, 80):
            for dy in (-80, 0, 80):
                got = nearest_block(pts[:, 0] + dx, pts[:, 1] + dy)
                assert {(int(a), int(b)) for a, b in got} <= allowed
    # the flights: every step's block among the test blocks
    nav = tmp_path / "nav"
    ok("navigate", root, "--localizer", "oracle+noise", "--routes", out, "--out", nav)
    steps = pd.read_csv(nav / "steps.csv")
    steps = steps[steps["event"] != "left-map"]
    assert {(int(a), int(b)) for a, b in zip(steps.block_x, steps.block_y, strict=True)} <= allowed
    # without --split, routes of the same seeds leave the test ground
    ds = EvalDataset(root)
    free = generate_routes(ds, TEST_CITY, 4, seed=0, min_length=300)
    on = generate_routes(ds, TEST_CITY, 4, seed=0, min_length=300,
                         ground=split_ground(ds, "test", TEST_CITY))  # fmt: skip
    assert any(
        not {(int(a), int(b)) for a, b in nearest_block(*densified(r.xy).T)} <= allowed
        for r in free
    )
    assert all(
        {(int(a), int(b)) for a, b in nearest_block(*densified(r.xy).T)} <= allowed for r in on
    )


def test_split_ground_errors(held_out: Path, tmp_path: Path) -> None:
    from .conftest import invoke

    res = invoke("routes", held_out, "--split", "test", "--city", TRAIN_CITY, "--out",
                 tmp_path / "r.geojson")  # fmt: skip
    assert res.exit_code == 1 and "has no samples of split 'test'" in res.output
    assert not (tmp_path / "r.geojson").exists()
