"""The evaluator's commands through the CLI; every output is reopened and checked."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import pandas as pd
import pytest
from jsonschema import Draft202012Validator

from bearing_data.errors import ParameterError
from bearing_data.evaluation import (
    EvalDataset,
    Route,
    make_renderer,
    run_benchmark,
    write_routes,
)
from bearing_data.evaluation.commands import baseline_command, evaluate_command, navigate_command
from bearing_data.schemas import load_schema

from .conftest import invoke, ok


def valid(name: str, doc: Any) -> None:
    errors = list(Draft202012Validator(load_schema(name)).iter_errors(doc))
    assert not errors, [e.message[:300] for e in errors]


def pngs(folder: Path) -> list[Path]:
    found = sorted(folder.glob("*.png"))
    for p in found:
        img = cv2.imread(str(p))
        assert img is not None and min(img.shape[:2]) > 200, p
    return found


def test_baseline_then_evaluate_with_plots(sat_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "m2t.csv"
    ok("baseline", "m2t-oracle", sat_dataset, "--split", "test", "--out", pred)
    df = pd.read_csv(pred)
    assert len(df) == 630 and df["cos_pred"].isna().all()
    out, plots = tmp_path / "eval", tmp_path / "plots"
    result = ok("evaluate", sat_dataset, pred, "--split", "test", "--out", out, "--plots", plots)
    assert "| overall | 630 | 100.00 |" in result.output and "—" in result.output
    doc = json.loads((out / "evaluation.json").read_text())
    valid("evaluation", doc)
    assert doc["kind"] == "localization" and doc["overall"]["hsr"] is None
    assert doc["method"] == "m2t" and doc["n_evaluated"] == 630
    assert (out / "evaluation.md").read_text().startswith("| scope |")
    errors = pd.read_csv(out / "errors.csv")
    assert len(errors) == 630 and errors["recall_hit"].all()
    names = {p.name for p in pngs(plots)}
    assert names == {
        "error_histograms.png", "success_curves.png", "error_vs_overlap.png",
        "block_heatmap_e1bc.png", "sample_map_e1bc.png",
    }  # fmt: skip


def test_feature_matching_baseline_reports_failures(sat_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "fm.csv"
    result = ok("baseline", "feature-matching", sat_dataset, "--limit", "12", "--out", pred)
    assert "queries/s" in result.output and "matching failures" in " ".join(result.output.split())
    df = pd.read_csv(pred)
    assert len(df) == 12 and {"failed", "n_inliers"} <= set(df.columns)
    res = ok("evaluate", sat_dataset, pred, "--partial", "--out", tmp_path / "e")
    assert "HSR@15" in res.output


def test_oracle_noise_params_and_bad_usage(sat_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "noisy.csv"
    ok("baseline", "oracle+noise", sat_dataset, "--param", "sigma_m=3", "--param", "seed=2",
       "--out", pred)  # fmt: skip
    assert pd.read_csv(pred)["cos_pred"].notna().all()
    bad = invoke("baseline", "nope", sat_dataset, "--out", pred)
    assert bad.exit_code == 2 and "unknown localizer" in bad.output
    bad = invoke("baseline", "oracle+noise", sat_dataset, "--param", "sigma", "--out", pred)
    assert bad.exit_code == 2 and "KEY=VALUE" in bad.output


def test_evaluate_without_split_column(sat_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "m2t.csv"
    ok("baseline", "m2t-oracle", sat_dataset, "--split", "all", "--out", pred)
    meta = pd.read_csv(sat_dataset / "metadata.csv", dtype={"city_id": str})
    copy = tmp_path / "copy"  # the same dataset without the split column
    copy.mkdir()
    for sub in ("cities", "tiles"):
        (copy / sub).symlink_to(sat_dataset / sub, target_is_directory=True)
    meta.drop(columns="split").to_csv(copy / "metadata.csv", index=False)
    (copy / "tiles.csv").write_text((sat_dataset / "tiles.csv").read_text())
    result = invoke("evaluate", copy, pred, "--out", tmp_path / "e")
    assert result.exit_code == 1
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "bearing-data split" in lines[0] and "--split all" in lines[0]
    ok("evaluate", copy, pred, "--split", "all", "--out", tmp_path / "e")


def test_routes_navigate_and_plots(sat_dataset: Path, tmp_path: Path) -> None:
    routes = tmp_path / "routes.geojson"
    result = ok("routes", sat_dataset, "--city", "e1bc", "--n", "2", "--seed", "5", "--out", routes)
    assert "wrote 2 routes" in result.output
    valid("routes", json.loads(routes.read_text()))
    out, plots = tmp_path / "nav", tmp_path / "navplots"
    result = ok("navigate", sat_dataset, "--localizer", "oracle+noise", "--routes", routes,
                "--out", out, "--plots", plots)  # fmt: skip
    assert "SR@20 100.00 %" in result.output
    doc = json.loads((out / "navigation.json").read_text())
    valid("evaluation", doc)
    assert doc["kind"] == "navigation" and doc["overall"]["n_routes"] == 2
    steps = pd.read_csv(out / "steps.csv")
    assert set(steps["route_id"]) == {"e1bc_r00", "e1bc_r01"}
    assert len(pngs(plots)) == 2
    bad = invoke("navigate", sat_dataset, "--localizer", "m2t-oracle", "--routes", routes,
                 "--heading", "sideways")  # fmt: skip
    assert bad.exit_code == 2 and "--heading" in bad.output


@pytest.mark.parametrize("split", ["test"])
def test_benchmark_prints_the_paper_table(sat_dataset: Path, tmp_path: Path, split: str) -> None:
    out = tmp_path / "bench"
    result = ok("benchmark", sat_dataset, "--split", split, "--limit", "16", "--n-routes", "1",
                "--out", out)  # fmt: skip
    header = "| Method | R@1 | LSR@15 | HSR@15 | MLE (m) | MHE (°) | SR@20 | SPL | NE (m) |"
    assert header in result.output
    for method in ("m2t-oracle", "m2t-retrieval", "feature-matching"):
        assert f"| {method} |" in result.output
    doc = json.loads((out / "benchmark.json").read_text())
    valid("evaluation", doc)
    assert [m["method"] for m in doc["methods"]] == ["m2t-oracle", "m2t-retrieval",
                                                     "feature-matching"]  # fmt: skip
    assert (out / "benchmark.md").read_text().splitlines()[0] == header
    for name in ("predictions_feature-matching.csv", "steps_m2t-oracle.csv", "routes.geojson"):
        assert (out / name).is_file()
    for rel in ("evaluation_m2t-oracle.json", "navigation_feature-matching.json"):
        valid("evaluation", json.loads((out / rel).read_text()))


def test_python_callers_get_the_commands_checks(
    sat_dataset: Path, ds: EvalDataset, routes: list[Route], tmp_path: Path
) -> None:
    """The value checks live in the library: the same one-line errors without the CLI."""
    path = write_routes(routes[:1], tmp_path / "routes.geojson")
    out = tmp_path / "nav"
    with pytest.raises(ParameterError, match="--heading 'sideways' is unknown"):
        navigate_command(sat_dataset, "oracle+noise", path, out, heading="sideways")
    with pytest.raises(ParameterError, match="--coords 'polar' is unknown"):
        navigate_command(sat_dataset, "oracle+noise", path, out, coords="polar")
    with pytest.raises(ParameterError, match="--uav-tilt needs --view uav"):
        make_renderer(ds, "sat", tilt_deg=10.0)
    with pytest.raises(ParameterError, match="--n-routes is 0"):
        run_benchmark(ds, "test", n_routes=0)
    with pytest.raises(ParameterError, match="sigma_m=x is not a number"):
        baseline_command("oracle+noise", sat_dataset, tmp_path / "p.csv", params=["sigma_m=x"])
    assert not out.exists() and not (tmp_path / "p.csv").exists()


def test_evaluate_command_writes_the_reports_files(sat_dataset: Path, tmp_path: Path) -> None:
    pred = tmp_path / "pred.csv"
    run = baseline_command("m2t-oracle", sat_dataset, pred, limit=20, params={})
    assert run.stats.n == 20 and run.skipped == 0 and pred.is_file()
    report, figures = evaluate_command(sat_dataset, pred, tmp_path / "ev", partial=True)
    assert figures == []
    for name, text in report.files().items():
        assert (tmp_path / "ev" / name).read_text(encoding="utf-8") == text
