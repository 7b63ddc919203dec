"""Tests for the query epoch spec (``QueryEpochSpec``), its resolution, and the recipe's
``synthetic.query`` key: good values parse into the frozen spec, bad ones are one-line errors."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from bearing_data.cli import app
from bearing_data.errors import ParameterError, RecipeError
from bearing_data.recipes import load_recipe, parse_recipe
from bearing_data.schemas import validator
from bearing_data.sources.synth import DEFAULT_GAP, QueryEpochSpec
from bearing_data.sources.synth.epoch_spec import resolve_params


def recipe(query: Any) -> dict[str, Any]:
    synthetic: dict[str, Any] = {"seed": 2, "size": 512, "gsd": 0.25}
    if query is not None:
        synthetic["query"] = query
    return {"name": "q", "cities": [{"id": "s1", "synthetic": synthetic}]}


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"gap": 1.5}, "query.gap 1.5 is outside [0, 1]"),
        ({"gap": -0.1}, "query.gap -0.1 is outside [0, 1]"),
        ({"buildings_removed": -0.2}, "query.buildings_removed -0.2 is outside [0, 1]"),
        ({"transients_moved": 1.2}, "query.transients_moved 1.2 is outside [0, 1]"),
        ({"sun_elevation_deg": 0.0}, "query.sun_elevation_deg 0 is outside (0, 90]"),
        ({"sun_elevation_deg": 95.0}, "query.sun_elevation_deg 95 is outside (0, 90]"),
        ({"sun_azimuth_deg": 360.0}, "query.sun_azimuth_deg 360 is outside [0, 360)"),
        ({"exposure": 0.0}, "query.exposure 0 is outside > 0"),
        ({"jpeg_quality": 101}, "query.jpeg_quality 101 is outside [0, 100]"),
        ({"jpeg_quality": 50.5}, "query.jpeg_quality 50.5 is not a whole number"),
        ({"noise": math.nan}, "query.noise nan is outside [0, 64]"),
        ({"season": "winter"}, "query.season 'winter' is not a number"),
        ({"blur_px": True}, "query.blur_px True is not a number"),
    ],
)
def test_bad_values_are_one_line_parameter_errors(kwargs: dict[str, Any], words: str) -> None:
    with pytest.raises(ParameterError) as info:
        QueryEpochSpec(**kwargs)
    text = str(info.value)
    assert words in text and "\n" not in text


def test_from_dict_refuses_an_unknown_key() -> None:
    with pytest.raises(ParameterError, match="query has no key 'sun'"):
        QueryEpochSpec.from_dict({"gap": 0.5, "sun": 10})
    assert QueryEpochSpec.from_dict({"gap": 0.25, "noise": 3}) == QueryEpochSpec(gap=0.25, noise=3)


def test_which_gap_fills_the_parameters_not_given() -> None:
    ref_az, ref_el = 200.0, 40.0
    empty = resolve_params(QueryEpochSpec(), ref_az, ref_el, 0)
    assert empty.gap == DEFAULT_GAP and empty.season == pytest.approx(DEFAULT_GAP)
    zero = resolve_params(QueryEpochSpec(gap=0.0), ref_az, ref_el, 0)
    assert (zero.sun_azimuth_deg, zero.sun_elevation_deg) == (ref_az, ref_el)
    assert (zero.season, zero.noise, zero.exposure, zero.gamma, zero.jpeg_quality) == (
        0,
        0,
        1,
        1,
        0,
    )
    only = resolve_params(QueryEpochSpec(sun_elevation_deg=20.0), ref_az, ref_el, 0)
    assert only.sun_elevation_deg == 20.0 and only.sun_azimuth_deg == ref_az and only.blur_px == 0
    full = resolve_params(QueryEpochSpec(gap=1.0), ref_az, ref_el, 0)
    turned = abs((full.sun_azimuth_deg - ref_az + 180.0) % 360.0 - 180.0)
    assert turned == pytest.approx(150.0)
    assert full.jpeg_quality == 30 and full.blur_px == pytest.approx(1.5)
    # a larger gap goes further the same way
    half = resolve_params(QueryEpochSpec(gap=0.5), ref_az, ref_el, 0)
    for name in ("sun_elevation_deg", "exposure", "gamma", "white_balance", "saturation"):
        a, b, c = getattr(zero, name), getattr(half, name), getattr(full, name)
        assert (a <= b <= c) or (a >= b >= c), name


def test_recipe_parses_query_into_the_frozen_spec(tmp_path: Path) -> None:
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(recipe({"gap": 0.3, "sun_elevation_deg": 30})))
    r = load_recipe(path)
    spec = r.cities[0].synthetic
    assert spec is not None and spec.query == QueryEpochSpec(gap=0.3, sun_elevation_deg=30)
    assert spec.center == (139.6929, 35.6709) and spec.size == 512
    written = r.to_dict()["cities"][0]["synthetic"]
    assert written["query"] == {"gap": 0.3, "sun_elevation_deg": 30}
    assert not list(validator("recipe").iter_errors(recipe(written["query"])))
    plain = parse_recipe(recipe(None), tmp_path)
    assert plain.cities[0].synthetic is not None and plain.cities[0].synthetic.query is None
    assert "query" not in plain.to_dict()["cities"][0]["synthetic"]
    default = parse_recipe(recipe({}), tmp_path).cities[0].synthetic
    assert default is not None and default.query == QueryEpochSpec()


@pytest.mark.parametrize(
    ("query", "words"),
    [
        ({"gap": 1.5}, "gap"),
        ({"buildings_added": -1}, "buildings_added"),
        ({"sun_elevation_deg": 0}, "sun_elevation_deg"),
        ({"sun_elevation_deg": 91}, "sun_elevation_deg"),
        ({"gapp": 0.5}, "gapp"),
        ({"jpeg_quality": 20.5}, "jpeg_quality"),
    ],
)
def test_bad_recipe_query_is_a_one_line_recipe_error(
    tmp_path: Path, query: dict[str, Any], words: str
) -> None:
    with pytest.raises(RecipeError) as info:
        parse_recipe(recipe(query), tmp_path)
    text = str(info.value)
    assert words in text and "\n" not in text


def test_build_with_a_bad_query_exits_2_with_one_line_and_writes_nothing(tmp_path: Path) -> None:
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(recipe({"gap": 2})))
    out = tmp_path / "ds"
    result = CliRunner().invoke(app, ["build", str(path), "--out", str(out)])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:") and "gap" in lines[0]
    assert "Traceback" not in result.output
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.yaml"]
