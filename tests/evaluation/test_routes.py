"""Navigation routes: the generator's rules, the GeoJSON round trip, the reference route JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator

from bearing_data.errors import DatasetError
from bearing_data.evaluation import (
    EvalDataset,
    Route,
    fly_route,
    generate_routes,
    is_navigable,
    make_localizer,
    read_routes,
    routes_to_geojson,
    write_routes,
)
from bearing_data.schemas import load_schema

CITY = "e1bc"


def test_generated_routes_follow_the_rules(ds: EvalDataset, routes: list[Route]) -> None:
    grid = ds.city(CITY).grid
    for r in routes:
        assert 10 <= r.n_waypoints <= 13
        assert 500.0 <= r.length_m <= 1200.0
        assert all(is_navigable(grid, float(x), float(y)) for x, y in r.xy)
        legs = ds.city(CITY).georef.distances(r.xy[:-1], r.xy[1:])
        assert legs.min() >= 30.0 - 1e-6
    again = generate_routes(ds, CITY, 2, seed=0)
    assert all(np.array_equal(a.xy, b.xy) for a, b in zip(routes[:2], again, strict=True))
    other = generate_routes(ds, CITY, 1, seed=1)
    assert not np.array_equal(other[0].xy, routes[0].xy)
    with pytest.raises(DatasetError, match="could not fit"):
        generate_routes(ds, CITY, 1, min_length=5000, max_length=6000, max_attempts=20)


def test_route_files_round_trip(ds: EvalDataset, routes: list[Route], tmp_path: Path) -> None:
    path = write_routes(routes, tmp_path / "routes.geojson")
    doc = json.loads(path.read_text())
    assert not list(Draft202012Validator(load_schema("routes")).iter_errors(doc))
    back = read_routes(path, ds)
    assert [r.route_id for r in back] == [r.route_id for r in routes]
    for a, b in zip(routes, back, strict=True):
        np.testing.assert_allclose(a.xy, b.xy, atol=1e-6)
        assert a.length_m == pytest.approx(b.length_m)
    assert routes_to_geojson(back)["features"][0]["properties"]["n_waypoints"] >= 10


def test_reference_route_json(ds: EvalDataset, routes: list[Route], tmp_path: Path) -> None:
    r = routes[1]
    legs = np.r_[0.0, np.cumsum(ds.city(CITY).georef.distances(r.xy[:-1], r.xy[1:]))]
    ref = {
        str(i): {"node_id": i, "xy": [float(x), float(y)], "lnglat": [float(lo), float(la)],
                 "total_length": float(legs[i])}
        for i, ((x, y), (lo, la)) in enumerate(zip(r.xy, r.lnglat, strict=True))
    }  # fmt: skip
    path = tmp_path / "34bc_50.json"
    path.write_text(json.dumps(ref))
    (got,) = read_routes(path, ds, CITY)
    np.testing.assert_allclose(got.xy, r.xy, atol=1e-6)
    assert got.route_id == "34bc_50" and "lnglat" in got.source and not got.notes
    # lon/lat of another place: the pixel xy are used instead (e.g. a synthetic stand-in city)
    for node in ref.values():
        node["lnglat"] = [0.0, 0.0]
    path.write_text(json.dumps(ref))
    (xy_route,) = read_routes(path, ds, CITY)
    np.testing.assert_allclose(xy_route.xy, r.xy)
    assert "xy" in xy_route.source
    result = fly_route(xy_route, make_localizer("oracle+noise"), ds)
    assert result.success
    path.write_text("[1, 2]")
    with pytest.raises(DatasetError, match="neither"):
        read_routes(path, ds, CITY)
