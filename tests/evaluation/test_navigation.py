"""The Bearing-Naver loop: zero-noise and noisy oracles, stops, heading modes, per-step
records, and the renderer plug-in (routes: test_routes.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
from jsonschema import Draft202012Validator

from bearing_data.evaluation import (
    STEP_COLUMNS,
    BaseLocalizer,
    BlockContext,
    EvalDataset,
    NavigationConfig,
    Prediction,
    Route,
    fly_route,
    make_localizer,
    navigate,
)
from bearing_data.schemas import load_schema

CITY = "e1bc"


def test_zero_noise_oracle_completes_every_route(ds: EvalDataset, routes: list[Route]) -> None:
    for mode in ("reference", "estimated"):
        cfg = NavigationConfig(heading_mode=mode)  # type: ignore[arg-type]
        report = navigate(ds, make_localizer("oracle+noise"), routes, cfg)
        s = report.summary
        assert s["sr"] == 100.0, mode
        assert all(r.spl > 0.95 for r in report.results)
        assert s["spl"] > 95.0
        assert all(r.ne_m <= cfg.threshold_m for r in report.results)
        assert all(r.stop_reason == "goal" for r in report.results)
        assert all(r.waypoints_reached == r.route.n_waypoints for r in report.results)


def test_large_noise_lowers_success(ds: EvalDataset, routes: list[Route]) -> None:
    loud = {"sigma_m": 60.0, "sigma_deg": 90.0, "seed": 3}
    est = navigate(ds, make_localizer("oracle+noise", **loud), routes,
                   NavigationConfig(heading_mode="estimated"))  # fmt: skip
    assert est.summary["sr"] <= 50.0
    assert est.summary["ne_m"] > 40.0
    # with the reference rule a waypoint also counts when a (noisy) prediction lands near it,
    # so success can survive; the path length cannot
    ref = navigate(ds, make_localizer("oracle+noise", **loud), routes)
    assert ref.summary["spl"] < 80.0


def test_heading_errors_only_steer_in_estimated_mode(ds: EvalDataset, routes: list[Route]) -> None:
    route = routes[0]
    clean = fly_route(route, make_localizer("oracle+noise"), ds)
    turned = fly_route(route, make_localizer("oracle+noise", sigma_deg=25.0, seed=1), ds)
    np.testing.assert_allclose(turned.path, clean.path)  # reference: heading is set exactly
    est = fly_route(route, make_localizer("oracle+noise", sigma_deg=25.0, seed=1), ds,
                    NavigationConfig(heading_mode="estimated"))  # fmt: skip
    assert est.path.shape != clean.path.shape or not np.allclose(est.path, clean.path)
    assert est.records["heading_error_deg"].dropna().mean() > 5.0
    # heading-less localizers keep the commanded heading in estimated mode
    m2t = fly_route(route, make_localizer("m2t-oracle"), ds,
                    NavigationConfig(heading_mode="estimated"))  # fmt: skip
    assert m2t.records["pred_heading_deg"].isna().all()


class _FarWest(BaseLocalizer):
    """Always believes it is far west of the map: flies east until the view leaves it."""

    name = "far-west"
    has_heading = False
    uses_images = False
    uses_truth = False

    def predict(self, query_bgr: np.ndarray, block: BlockContext) -> Prediction:
        return Prediction(-60.0, 0.0)


def test_flight_stops_when_the_view_leaves_the_map(ds: EvalDataset, routes: list[Route]) -> None:
    r = fly_route(routes[0], _FarWest(), ds)
    assert r.stop_reason == "left-map" and not r.success and r.spl == 0.0
    assert r.records["event"].iloc[-1] == "left-map"
    assert r.ne_m > 0 and r.flown_m > 0


def test_step_limit(ds: EvalDataset, routes: list[Route]) -> None:
    r = fly_route(routes[0], make_localizer("oracle+noise"), ds,
                  NavigationConfig(step_limit_factor=0.2))  # fmt: skip
    assert r.stop_reason == "step-limit" and not r.success
    assert r.steps == math.ceil(0.2 * routes[0].length_m / 25.0)


def test_step_records_follow_the_schema(ds: EvalDataset, routes: list[Route]) -> None:
    report = navigate(ds, make_localizer("oracle+noise", sigma_m=3.0), routes[:1])
    steps = report.steps_frame()
    assert tuple(steps.columns) == STEP_COLUMNS
    schema = load_schema("evaluation")
    row_schema = {"$defs": schema["$defs"], **schema["$defs"]["step_row"]}
    v = Draft202012Validator(row_schema)
    for rec in steps.astype(object).where(steps.notna(), None).to_dict("records"):
        rec["reached_waypoints"] = rec["reached_waypoints"] or ""
        assert not list(v.iter_errors(rec)), rec
    assert steps["step"].tolist() == list(range(len(steps)))
    # the nominal position of step i+1 is the prediction of step i plus one commanded step
    d = ds.city(CITY).georef.distances(
        steps[["pred_x", "pred_y"]].to_numpy()[:-1],
        steps[["nominal_x", "nominal_y"]].to_numpy()[1:],
    )
    np.testing.assert_allclose(d, 25.0, rtol=1e-3)
    doc = report.to_dict()
    assert not list(Draft202012Validator(schema).iter_errors(json.loads(json.dumps(doc))))


def test_view_renderer_is_a_plugin(ds: EvalDataset, routes: list[Route]) -> None:
    calls: list[tuple[float, float, float]] = []

    class Grey:
        def render(self, city_id: str, u: float, v: float, heading_deg: float) -> np.ndarray:
            calls.append((u, v, heading_deg))
            return np.full((256, 256, 3), 100, np.uint8)

    r = fly_route(routes[0], make_localizer("feature-matching"), ds,
                  NavigationConfig(step_limit_factor=0.1), renderer=Grey())  # fmt: skip
    assert len(calls) == r.steps + 1
    assert r.localizer_failures == len(calls)  # a grey view cannot be matched
    assert isinstance(r.records, pd.DataFrame)
