"""The reference layout: a reference-named JPEG without sidecar gets the reference's own grid
(the route files' waypoints land on their xy), resolution tags and the pyramid columns."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from bearing_data.sources.city import load_city
from bearing_data.sources.reference import pyramid_columns, resolution_tag

#: ../shared/reference-data beside the checkout (tests/sources/ -> repo root -> its parent).
REFERENCE_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "reference-data"
ROUTES = ("wps34bc_50.json", "wps34bc_51.json")
TOKYO = "35.67091338738739_139.69289911300856_1791.95_1024_1024_4326_city.jpg"


@pytest.fixture(scope="module")
def tokyo_without_sidecar(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ref") / TOKYO
    Image.fromarray(np.full((4096, 4096, 3), 90, np.uint8)).save(path, quality=30)
    return path


@pytest.mark.parametrize("route", ROUTES)
def test_route_waypoints_land_on_their_xy(tokyo_without_sidecar: Path, route: str) -> None:
    path = REFERENCE_DATA / route
    if not path.is_file():
        pytest.skip(f"reference route file {path} is absent (../shared/reference-data)")
    waypoints = json.loads(path.read_text())
    city = load_city(tokyo_without_sidecar, "34bc")
    xy = np.array([w["xy"] for w in waypoints.values()], float)
    lnglat = np.array([w["lnglat"] for w in waypoints.values()], float)
    x, y = city.georef.lonlat_to_pixel(lnglat[:, 0], lnglat[:, 1])
    assert len(xy) >= 10
    assert np.hypot(x - xy[:, 0], y - xy[:, 1]).max() < 0.25


def test_name_only_grid_is_111000_m_per_degree(tokyo_without_sidecar: Path) -> None:
    g = load_city(tokyo_without_sidecar, "34bc").georef
    lat0 = 35.67091338738739
    a, _, _, _, e, _ = tuple(g.transform)[:6]
    assert -e == pytest.approx(1024 / 4096 / 111000, rel=1e-12)
    assert a == pytest.approx(1024 / 4096 / (111000 * math.cos(math.radians(lat0))), rel=1e-12)
    # true metres still come from the geodesic on that grid: 0.4 % more than 1024 m east
    assert g.distance((0, 2048), (4096, 2048)) == pytest.approx(1028.1, abs=0.5)


@pytest.mark.parametrize(
    ("gsd", "size", "tag"),
    [
        (0.125, 4096, "124k"), (0.25, 4096, "254k"), (0.5, 4096, "504k"), (1.0, 4096, "1m4k"),
        (0.125, 8192, "124k"), (0.5, 2048, "504k"), (1.0, 1024, "1m4k"), (0.2499, 4096, "254k"),
        (0.25, 1024, "251k"), (0.3, 1024, "301k"), (0.25, 512, "25512p"),
    ],
)  # fmt: skip
def test_resolution_tags(gsd: float, size: int, tag: str) -> None:
    assert resolution_tag(gsd, size) == tag


@pytest.mark.parametrize(
    ("gsd", "pyr", "fov"), [(0.125, 1, 32), (0.25, 2, 64), (0.5, 4, 128), (1.0, 8, 256)]
)
def test_pyramid_columns_of_the_reference_levels(gsd: float, pyr: int, fov: float) -> None:
    alt = 102.2628 * pyr
    cols = pyramid_columns(gsd, 256, alt)
    assert cols == pytest.approx({"pyr": pyr, "alt": alt, "alt_norm": 1.0, "fov": fov})
    assert pyramid_columns(gsd, 256, alt / 2)["alt_norm"] == pytest.approx(0.5)


def test_pyramid_columns_between_levels() -> None:
    cols = pyramid_columns(0.3, 256, 200.0)
    assert cols["pyr"] == pytest.approx(2.4)
    assert cols["alt"] == pytest.approx(102.2628 * 2.4)
    assert cols["fov"] == pytest.approx(76.8)
