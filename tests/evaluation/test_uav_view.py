"""The evaluator on the rendered UAV view: ``--view uav`` for baseline, evaluate, navigate and
benchmark, the query loader, and the navigation loop's :class:`UavViewRenderer`."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import pytest

from bearing_data.build import build
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.evaluation import (
    BaseLocalizer,
    BlockContext,
    EvalDataset,
    Prediction,
    Route,
    UavViewRenderer,
    generate_routes,
    make_renderer,
    navigate,
    predict_rows,
    write_routes,
)
from bearing_data.evaluation.localizer import ImageBGR
from bearing_data.io.tables import table_to_csv
from bearing_data.recipes import parse_recipe

from .conftest import invoke, ok

CITY = "v1bc"
#: 9 blocks x 10 poses; UAV views for sample_index < 4 (36); test split sample_index < 7 (63).
UAV_SECTION: dict[str, Any] = {"tilt_deg": [5, 25], "per_block": 4}


@pytest.fixture(scope="module")
def uav_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1024 px synthetic city with a DSM, 90 samples, 36 UAV views, a split column."""
    root = tmp_path_factory.mktemp("evaluav") / "ds"
    recipe = parse_recipe(
        {
            "name": "eval-uav-test",
            "seed": 11,
            "sampling": {"per_block": 10},
            "cities": [{"id": CITY, "synthetic": {"seed": 3, "size": 1024, "gsd": 0.25}}],
            "uav": UAV_SECTION,
        },
        root.parent,
    )
    build(recipe, root)
    meta = pd.read_csv(root / "metadata.csv", dtype={"city_id": str}, keep_default_na=False)
    meta["split"] = ["test" if i < 7 else "train" for i in meta["sample_index"]]
    (root / "metadata.csv").write_text(table_to_csv(meta))
    return root


@pytest.fixture(scope="module")
def ds(uav_dataset: Path) -> EvalDataset:
    return EvalDataset(uav_dataset)


@pytest.fixture(scope="module")
def route(ds: EvalDataset) -> Route:
    return generate_routes(ds, CITY, 1, seed=3, min_length=150, max_length=250,
                           min_waypoints=4, max_waypoints=5)[0]  # fmt: skip


def test_queries_select_the_uav_views(ds: EvalDataset) -> None:
    sat, skipped = ds.queries("test", "sat")
    assert len(sat) == 63 and skipped == 0
    uav, skipped = ds.queries("test", "uav")
    assert len(uav) == 36 and skipped == 27
    assert (uav["sample_index"] < 4).all() and (uav["uav_path"] != "").all()
    with pytest.raises(ParameterError, match="--view 'oblique'"):
        ds.queries("test", "oblique")


def test_predict_rows_reads_the_uav_images(ds: EvalDataset) -> None:
    seen: list[ImageBGR] = []

    class Spy(BaseLocalizer):
        name = "spy"
        uses_images = True

        def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
            seen.append(query_bgr)
            return Prediction(0.0, 0.0)

    rows = ds.queries("test", "uav")[0].iloc[:2]
    predict_rows(Spy(), ds, rows, view="uav")
    predict_rows(Spy(), ds, rows, view="sat")
    assert len(seen) == 4 and all(s.shape == (256, 256, 3) for s in seen)
    assert not np.array_equal(seen[0], seen[2])  # the UVP is not the satellite-view patch


def test_baseline_and_evaluate_on_the_uav_view(uav_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "fm.csv"
    result = ok("baseline", "feature-matching", uav_dataset, "--view", "uav", "--out", pred)
    assert "27 of 63 samples of split 'test' have no UAV view" in result.output
    df = pd.read_csv(pred)
    assert len(df) == 36
    out = tmp_path / "eval"
    result = ok("evaluate", uav_dataset, pred, "--view", "uav", "--out", out)
    assert "| overall | 36 |" in result.output
    doc = json.loads((out / "evaluation.json").read_text())
    assert doc["n_evaluated"] == 36 and doc["n_split"] == 36
    assert any("27 of 63 split samples have no UAV view" in n for n in doc["notes"])
    assert doc["overall"]["mle_m"] < 15.0  # SIFT still localizes the oblique views
    bad = invoke("evaluate", uav_dataset, pred, "--out", out)  # sat view: 63 samples wanted
    assert bad.exit_code != 0 and "predictions cover 36 of 63" in bad.output
    oracle = tmp_path / "oracle.csv"
    ok("baseline", "m2t-oracle", uav_dataset, "--view", "uav", "--limit", "5", "--out", oracle)
    assert len(pd.read_csv(oracle)) == 5


def test_uav_view_without_uav_samples_is_one_line(sat_dataset: Path, tmp_path: Path) -> None:
    bad = invoke("baseline", "m2t-oracle", sat_dataset, "--view", "uav", "--out", tmp_path / "p")
    assert bad.exit_code != 0 and "has a UAV view" in bad.output
    with pytest.raises(DatasetError, match="none of the 630 samples of split 'test'"):
        EvalDataset(sat_dataset).queries("test", "uav")


def test_renderer_draws_per_pose_or_fixes_the_tilt(ds: EvalDataset) -> None:
    r = UavViewRenderer(ds)
    assert r.seed == 11 and r.spec.tilt_deg == (5, 25)
    a, b = r.render(CITY, 500.0, 480.0, 30.0), r.render(CITY, 500.0, 480.0, 30.0)
    assert a.shape == (256, 256, 3) and np.array_equal(a, b)
    tilts = {r.camera(CITY, 500.0, 480.0 + k, 30.0).tilt_deg for k in range(5)}
    assert len(tilts) == 5 and all(5 <= t <= 25 for t in tilts)
    fixed = UavViewRenderer(ds, tilt_deg=0.0)
    assert fixed.camera(CITY, 500.0, 480.0, 30.0).tilt_deg == 0.0
    assert isinstance(make_renderer(ds, "uav"), UavViewRenderer)
    with pytest.raises(ParameterError):
        make_renderer(ds, "oblique")


def test_navigation_renders_the_uav_view_at_the_real_pose(ds: EvalDataset, route: Route) -> None:
    renderer = UavViewRenderer(ds, tilt_deg=10.0)
    calls: list[tuple[float, float, float]] = []

    class Truthful(BaseLocalizer):
        """The true pose; records the views it is given."""

        name = "truthful"
        uses_images = True
        uses_truth = True
        has_heading = True

        def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
            t = block.truth
            assert t is not None
            assert np.array_equal(query_bgr, renderer.render(block.city_id, t.u, t.v,
                                                             t.heading_deg))  # fmt: skip
            calls.append((t.u, t.v, t.heading_deg))
            x, y = block.to_norm(t.u, t.v)
            h = np.radians(t.heading_deg)
            return Prediction(x, y, float(np.cos(h)), float(np.sin(h)))

    report = navigate(ds, Truthful(), [route], renderer=renderer)
    assert report.results[0].success and len(calls) == report.results[0].steps + 1


def test_navigate_and_benchmark_with_view_uav(
    uav_dataset: Path, route: Route, tmp_path: Path
) -> None:
    routes = tmp_path / "routes.geojson"
    write_routes([route], routes)
    out = tmp_path / "nav"
    result = ok("navigate", uav_dataset, "--localizer", "oracle+noise", "--routes", routes,
                "--view", "uav", "--out", out)  # fmt: skip
    assert "SR@20 100.00 %" in result.output
    assert "view: uav" in json.loads((out / "navigation.json").read_text())["notes"]
    bad = invoke("navigate", uav_dataset, "--localizer", "oracle+noise", "--routes", routes,
                 "--uav-tilt", "10")  # fmt: skip
    assert bad.exit_code != 0 and "--uav-tilt needs --view uav" in bad.output
    bench = tmp_path / "bench"
    result = ok("benchmark", uav_dataset, "--view", "uav", "--uav-tilt", "10", "--limit", "8",
                "--method", "m2t-retrieval", "--routes", routes, "--out", bench)  # fmt: skip
    assert "| m2t-retrieval |" in result.output
    doc = json.loads((bench / "benchmark.json").read_text())
    assert doc["n_samples"] == 8
    assert any("27 of 63 split samples have none" in n for n in doc["notes"])
    nav = json.loads((bench / "navigation_m2t-retrieval.json").read_text())
    assert "view: uav" in nav["notes"]


def test_renderer_flies_over_the_query_epoch_with_source_query(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """``uav: {source: query}``: the navigation renderer ray-casts over the query epoch and its
    own DSM, so at a sample's pose (fixed tilt, no photometry) it reproduces the build's UAV
    view of that sample (JPEG apart), not the reference epoch's view."""
    root = tmp_path_factory.mktemp("evaluavq") / "ds"
    fixed = {"tilt_deg": [12, 12], "per_block": 1, "photometric": {"enabled": False},
             "haze": {"enabled": False}, "shadow": {"enabled": False}}  # fmt: skip
    data = {"name": "eval-uav-query", "seed": 5, "sampling": {"per_block": 2},
            "uav": {**fixed, "source": "query"},
            "cities": [{"id": "q3bc", "synthetic": {"seed": 3, "size": 768,
                                                    "query": {"gap": 1.0}}}]}  # fmt: skip
    build(parse_recipe(data, root.parent), root)
    ds = EvalDataset(root)
    query_renderer, reference_renderer = UavViewRenderer(ds), UavViewRenderer(ds)
    assert query_renderer.spec.source == "query"
    reference_renderer.spec = replace(query_renderer.spec, source="reference")
    meta = pd.read_csv(root / "metadata.csv", dtype={"city_id": str}, keep_default_na=False)
    rows = meta[meta["uav_path"] != ""]
    assert len(rows) == 4
    to_query, to_reference = [], []
    for _, row in rows.iterrows():
        stored = cv2.imread(str(root / row["uav_path"])).astype(np.float32)
        pose = ("q3bc", float(row["u"]), float(row["v"]), float(row["heading_deg"]))
        to_query.append(np.abs(query_renderer.render(*pose) - stored).mean())
        to_reference.append(np.abs(reference_renderer.render(*pose) - stored).mean())
    assert max(to_query) < 3.0  # the same view, up to the JPEG encode
    assert min(to_reference) > 15.0  # another epoch: the gap-1.0 look
