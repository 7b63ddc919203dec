"""The target grid: CRS choice, centre, size rounding, pixel size; expected values from pyproj."""

from __future__ import annotations

import pytest
from affine import Affine
from pyproj import CRS, Geod, Transformer
from pyproj.aoi import AreaOfInterest
from pyproj.database import query_utm_crs_info

from bearing_data.errors import GeoreferenceError, ParameterError
from bearing_data.sources.grid import Aoi, GridRequest, SourceExtent, target_grid

TOKYO = (139.69, 35.67)


def utm_of(lon: float, lat: float) -> CRS:
    """pyproj's own UTM zone of a point (WGS 84 / UTM zone ...)."""
    infos = query_utm_crs_info("WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    return CRS.from_epsg(next(int(i.code) for i in infos if i.name.startswith("WGS 84 / UTM")))


def merc_source(center: tuple[float, float], half: float = 3000.0, px: float = 0.6) -> SourceExtent:
    x, y = Transformer.from_crs(4326, 3857, always_xy=True).transform(*center)
    n = int(2 * half / px)
    tf = Affine(px, 0.0, x - half, 0.0, -px, y + half)
    return SourceExtent(CRS.from_epsg(3857), (x - half, y - half, x + half, y + half), tf, n, n)


def test_utm_grid_centred_on_the_aoi() -> None:
    aoi = Aoi(center=TOKYO, size_m=(512.0, 512.0))
    grid = target_grid(GridRequest(aoi=aoi, gsd=1.0), merc_source(TOKYO), 256)
    crs = utm_of(*TOKYO)
    assert crs.to_epsg() == 32654 and grid.crs == crs
    e, n = Transformer.from_crs(4326, crs, always_xy=True).transform(*TOKYO)
    assert (grid.width, grid.height) == (512, 512)
    assert tuple(grid.transform)[:6] == (1.0, 0.0, e - 256.0, 0.0, -1.0, n + 256.0)


def test_utm_south_zone() -> None:
    sp = (-46.63, -23.55)
    grid = target_grid(GridRequest(aoi=Aoi(center=sp, size_m=(512.0, 512.0)), gsd=0.5),
                       merc_source(sp), 256)  # fmt: skip
    assert grid.crs == utm_of(*sp) and grid.crs.to_epsg() == 32723
    assert grid.transform.a == 0.5 and grid.width == 1024


@pytest.mark.parametrize(
    ("size", "expected"),
    [((1000.0, 1000.0), (1024, 1024)), ((900.0, 800.0), (1024, 768)),
     ((600.0, 1100.0), (512, 1024)), ((100.0, 100.0), (512, 512))],
)  # fmt: skip
def test_size_rounds_to_the_nearest_whole_tile(
    size: tuple[float, float], expected: tuple[int, int]
) -> None:
    grid = target_grid(
        GridRequest(aoi=Aoi(center=TOKYO, size_m=size), gsd=1.0), merc_source(TOKYO), 256
    )
    assert (grid.width, grid.height) == expected


def test_bounds_aoi() -> None:
    w, s, e, n = 139.68, 35.66, 139.70, 35.68
    grid = target_grid(GridRequest(aoi=Aoi(bounds=(w, s, e, n)), gsd=2.0), merc_source(TOKYO), 256)
    x0, y0, x1, y1 = Transformer.from_crs(4326, grid.crs, always_xy=True).transform_bounds(
        w, s, e, n, densify_pts=21
    )
    assert grid.width == 256 * round((x1 - x0) / 2.0 / 256)
    assert grid.transform.c + grid.width / 2 * 2.0 == pytest.approx((x0 + x1) / 2, abs=1e-6)
    assert grid.transform.f - grid.height / 2 * 2.0 == pytest.approx((y0 + y1) / 2, abs=1e-6)


def test_source_crs_keeps_the_source_lattice() -> None:
    src = merc_source(TOKYO, half=400.0, px=0.5)  # 1600 px
    grid = target_grid(GridRequest(crs="source"), src, 256)
    assert grid.crs == src.crs and (grid.width, grid.height) == (1536, 1536)
    assert tuple(grid.transform)[:6] == (0.5, 0.0, src.bounds[0] + 16.0, 0.0, -0.5,
                                         src.bounds[3] - 16.0)  # fmt: skip


def test_geographic_target_is_square_on_the_ground() -> None:
    centre = (15.6, 78.2)
    src = merc_source(centre, half=20000.0, px=5.0)
    aoi = Aoi(center=centre, size_m=(512.0, 512.0))
    grid = target_grid(GridRequest(aoi=aoi, gsd=1.0, crs="EPSG:4326"), src, 256)
    geod = Geod(ellps="WGS84")
    east = geod.inv(centre[0], centre[1], centre[0] + grid.transform.a, centre[1])[2]
    north = geod.inv(centre[0], centre[1], centre[0], centre[1] - grid.transform.e)[2]
    assert east == pytest.approx(1.0, rel=1e-4) and north == pytest.approx(1.0, rel=1e-4)
    assert grid.transform.c + 256 * grid.transform.a == pytest.approx(centre[0], abs=1e-12)


def test_default_gsd_is_the_source_ground_gsd() -> None:
    src = merc_source(TOKYO, half=400.0, px=0.5)
    grid = target_grid(GridRequest(aoi=Aoi(center=TOKYO, size_m=(256.0, 256.0))), src, 256)
    assert grid.crs.to_epsg() == 32654
    assert grid.transform.a == pytest.approx(src.ground_gsd)
    assert src.ground_gsd == pytest.approx(0.5 * 0.8123, rel=2e-3)  # cos(35.67 deg)


def test_bad_requests() -> None:
    with pytest.raises(ParameterError, match="gsd -1"):
        target_grid(GridRequest(gsd=-1.0), merc_source(TOKYO), 256)
    with pytest.raises(GeoreferenceError, match="outside the source"):
        target_grid(GridRequest(aoi=Aoi(center=(140.5, 35.67), size_m=(512.0, 512.0)), gsd=1.0),
                    merc_source(TOKYO), 256)  # fmt: skip
    with pytest.raises(ParameterError, match="crs 'EPSG:999999'"):
        target_grid(GridRequest(crs="EPSG:999999"), merc_source(TOKYO), 256)


def test_aoi_bounds_across_the_antimeridian() -> None:
    fiji = Aoi.from_dict({"bounds": [179.99, -17.01, -179.97, -16.99]})  # west > east: across
    assert fiji.center_lonlat() == pytest.approx(((179.99 + 180.03) / 2 - 360.0, -17.0), abs=1e-9)
    past = Aoi.from_dict({"bounds": [179.99, -17.01, 180.03, -16.99]})  # the same, east past 180
    assert past.bounds == pytest.approx((179.99, -17.01, -179.97, -16.99), abs=1e-9)
    assert Aoi.from_dict({"center": [180.5, 0.0], "size_m": 10}).center == (-179.5, 0.0)
    source = SourceExtent(CRS.from_epsg(4326), (179.9, -17.1, 180.1, -16.9),
                          Affine(1e-4, 0.0, 179.9, 0.0, -1e-4, -16.9), 2000, 2000)  # fmt: skip
    grid = target_grid(GridRequest(aoi=fiji, gsd=1.0), source, 256)
    assert grid.crs == utm_of(-179.99, -17.0)  # the zone of the centre, 180.01 E
    x0, y0, x1, y1 = Transformer.from_crs(4326, grid.crs, always_xy=True).transform_bounds(
        179.99, -17.01, -179.97, -16.99
    )  # pyproj's own antimeridian-aware bounds
    assert grid.transform.c + grid.width / 2 * 1.0 == pytest.approx((x0 + x1) / 2, abs=1e-6)
    assert grid.transform.f - grid.height / 2 * 1.0 == pytest.approx((y0 + y1) / 2, abs=1e-6)
    with pytest.raises(ParameterError, match="west = east"):
        Aoi.from_dict({"bounds": [-180.0, 0.0, 180.0, 1.0]})
