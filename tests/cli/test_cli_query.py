"""``--view query`` (the patches of a city's second epoch, recipe key ``query:``) through the
commands that take a view, each output reopened; the one-line errors of a dataset without
query patches and of a query image that does not cover the city."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml
from affine import Affine

from tests.build.test_build_query import UTM, X0, Y0, texture, write_tif
from tests.cli.cli_support import (
    BAD_DATA,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    inputs,
    ok,
    run_case,
    shared,
)

COMMANDS = (
    "build", "baseline", "evaluate", "navigate", "benchmark", "augment", "export-reference",
)  # fmt: skip


@pytest.fixture(scope="module")
def qds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1024 px city at 0.5 m whose query is the same ground another day (darker, lower
    contrast) on a larger, offset extent; split by blocks."""
    tmp = tmp_path_factory.mktemp("cli-query")
    big = texture(1124, 1)
    write_tif(tmp / "a.tif", big[50:-50, 50:-50], UTM, Affine(0.5, 0, X0 + 25, 0, -0.5, Y0 - 25))
    other_day = (big.astype(np.float32) * 0.7 + 20).astype(np.uint8)
    write_tif(tmp / "q.tif", other_day, UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    recipe = {"name": "cli-query", "seed": 2, "sampling": {"per_block": 2},
              "cities": [{"id": "cq", "image": "a.tif", "query": {"image": "q.tif"}}]}  # fmt: skip
    (tmp / "r.yaml").write_text(yaml.safe_dump(recipe))
    root = tmp / "ds"
    ok("build", tmp / "r.yaml", "--out", root)
    ok("split", root, "--strategy", "block", "--ratios", "0.5,0.25,0.25", "--seed", 1)
    return root


def _test_rows(root: Path) -> pd.DataFrame:
    meta = pd.read_csv(root / "metadata.csv", keep_default_na=False)
    return meta[meta["split"] == "test"]


def test_baseline_and_evaluate_on_query_patches(qds: Path, tmp_path: Path) -> None:
    pred = tmp_path / "pred.csv"
    ok("baseline", "feature-matching", qds, "--view", "query", "--out", pred)
    df = pd.read_csv(pred)
    assert len(df) == len(_test_rows(qds))
    out = tmp_path / "eval"
    ok("evaluate", qds, pred, "--view", "query", "--out", out)
    doc = json.loads((out / "evaluation.json").read_text())
    assert doc["n_evaluated"] == len(df)
    assert doc["overall"]["mle_m"] < 10.0  # SIFT matches the other day against the tiles


def test_navigate_and_benchmark_on_query_views(qds: Path, tmp_path: Path) -> None:
    routes = tmp_path / "routes.geojson"
    ok("routes", qds, "--n", 1, "--out", routes)
    out = tmp_path / "nav"
    ok("navigate", qds, "--localizer", "oracle+noise", "--routes", routes, "--view", "query",
       "--out", out)  # fmt: skip
    assert "view: query" in json.loads((out / "navigation.json").read_text())["notes"]
    bench = tmp_path / "bench"
    ok("benchmark", qds, "--view", "query", "--limit", 4, "--method", "m2t-retrieval",
       "--routes", routes, "--out", bench)  # fmt: skip
    assert json.loads((bench / "benchmark.json").read_text())["n_samples"] == 4


def test_augment_the_query_patches(qds: Path, tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(qds, root)
    ok("augment", root, "--view", "query", "--condition", "fog", "--split", "test")
    table = pd.read_csv(root / "weather/fog/metadata.csv", keep_default_na=False)
    assert len(table) == len(_test_rows(root))
    for row in table.itertuples():
        assert row.weather_path.startswith("query/") and (root / row.weather_path).is_file()
        src = cv2.imread(str(root / row.query_path))
        assert not np.array_equal(cv2.imread(str(root / row.weather_path)), src)
    ok("validate", root)  # the sample JSON's weather.view is "query"


def test_publish_carries_the_query_view(qds: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    hub = tmp_path / "hub"
    ok("publish", qds, "--repo-id", "me/q", "--dry-run", "--out", hub)
    assert list((hub / "data/query-view").glob("*.parquet"))
    card = (hub / "README.md").read_text()
    assert "`query-view` uses the patch of the city's second epoch" in card


def test_export_reference_with_query_patches(qds: Path, tmp_path: Path) -> None:
    out = tmp_path / "ref"
    ok("export-reference", qds, "--out", out, "--view", "query", "--paths", "relative")
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    ref = pd.read_csv(folder / "metadata/metadata.csv")
    meta = pd.read_csv(qds / "metadata.csv", keep_default_na=False)
    assert len(ref) == len(meta)
    for target, query in zip(ref["target_path"], meta["query_path"], strict=True):
        assert (out / target).read_bytes() == (qds / query).read_bytes()
    assert "query epoch" in (out / "EXPORT.txt").read_text()


def test_score_prints_the_misregistration(qds: Path, tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(qds, root)
    result = ok("score", root)
    assert "misregistration over 9 blocks: median" in result.output
    assert len(pd.read_csv(root / "misregistration.csv")) == 9


def _uncovered_recipe(ctx: Ctx) -> list[object]:
    folder = inputs(ctx)
    write_tif(folder / "a.tif", texture(512, 1), UTM, Affine(0.5, 0, X0, 0, -0.5, Y0))
    write_tif(folder / "q.tif", texture(512, 2), UTM, Affine(0.5, 0, X0 + 9000, 0, -0.5, Y0))
    recipe = {"name": "bad", "cities": [{"id": "qa", "image": "a.tif",
                                         "query": {"image": "q.tif"}}]}  # fmt: skip
    (folder / "r.yaml").write_text(yaml.safe_dump(recipe))
    return ["build", folder / "r.yaml", "--out", ctx.tmp / "out"]


NO_QUERY = ("has a query-epoch patch (empty query_path)", "query: {image: PATH}")
CASES = [
    Case("build-query-outside", _uncovered_recipe, BAD_DATA,
         ("the query image of city 'qa'", "does not cover the city: 100.0%")),
    Case("baseline-view-query-none", argv("baseline", "m2t-oracle", ds, "--view", "query",
                                          "--out", at("p.csv")), BAD_DATA, NO_QUERY),
    Case("evaluate-view-query-none", argv("evaluate", ds, shared("pred.csv"), "--view", "query",
                                          "--out", at("ev")), BAD_DATA, NO_QUERY),
    Case("navigate-view-query-none", argv("navigate", ds, "--localizer", "oracle+noise",
                                          "--routes", shared("routes.geojson"), "--view",
                                          "query", "--out", at("nav")), BAD_DATA,
         ("has a query image (recipe key query:)", "query: {image: PATH}")),
    Case("benchmark-view-query-none", argv("benchmark", ds, "--view", "query", "--out",
                                           at("bench")), BAD_DATA,
         ("has a query image (recipe key query:)", "query: {image: PATH}")),
    Case("augment-view-query-none", argv("augment", ds, "--view", "query"), BAD_DATA,
         ("no 'query_path' column", "query: {image: PATH}")),
    Case("export-reference-view-query-none", argv("export-reference", ds, "--out", at("exp"),
                                                  "--view", "query"), BAD_DATA,
         ("has no query-epoch patches", "query: {image: PATH}")),
]  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
