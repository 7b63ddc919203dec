"""City ingest of transforms that would give wrong labels: mirrored ones are flipped to north-up
(pixels, mask and DSM), non-square pixels are refused, rotated ones keep working."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from pyproj import Transformer

from bearing_data.errors import GeoreferenceError
from bearing_data.sources.city import load_city

CRS = "EPSG:32654"
W, H, GSD = 512, 768, 0.25
WEST, NORTH = 380_000.0, 3_950_000.0
NORTH_UP = Affine(GSD, 0, WEST, 0, -GSD, NORTH)


def write(path: Path, bands: np.ndarray, transform: Affine, crs: str | None = CRS,
          **extra: object) -> Path:  # fmt: skip
    """A GeoTIFF of (count, rows, cols) ``bands``."""
    count, rows, cols = bands.shape
    profile = {"driver": "GTiff", "width": cols, "height": rows, "count": count,
               "dtype": bands.dtype.name, "crs": crs, "transform": transform}  # fmt: skip
    with rasterio.open(path, "w", **profile, **extra) as ds:
        ds.write(bands)
    return path


def north_up_data() -> np.ndarray:
    """(3, H, W) pixels, each distinct enough that a flip cannot pass for the original."""
    rng = np.random.default_rng(0)
    return rng.integers(1, 255, (3, H, W), dtype=np.uint8)


def centre_lonlat_pyproj(transform: Affine, shape: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """lon/lat of every pixel centre of a ``shape`` (rows, cols) grid, with pyproj alone."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]] + 0.5
    a, b, c, d, e, f = tuple(transform)[:6]
    east, north = a * cols + b * rows + c, d * cols + e * rows + f
    lon, lat = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform(east, north)
    return np.asarray(lon), np.asarray(lat)


# the same ground written with row 0 at the south edge, column 0 at the east edge, or both
MIRRORS = {
    "south-up": (lambda a: a[:, ::-1, :], Affine(GSD, 0, WEST, 0, GSD, NORTH - H * GSD)),
    "east-left": (lambda a: a[:, :, ::-1], Affine(-GSD, 0, WEST + W * GSD, 0, -GSD, NORTH)),
    "both": (lambda a: a[:, ::-1, ::-1], Affine(-GSD, 0, WEST + W * GSD, 0, GSD, NORTH - H * GSD)),
}


@pytest.mark.parametrize("kind", sorted(MIRRORS))
def test_mirrored_transform_reads_north_up(tmp_path: Path, kind: str) -> None:
    data = north_up_data()
    mirror, tf = MIRRORS[kind]
    city = load_city(write(tmp_path / "m.tif", np.ascontiguousarray(mirror(data)), tf), "34bc")
    ref = load_city(write(tmp_path / "n.tif", data, NORTH_UP), "34bc")
    assert np.array_equal(city.rgb, np.moveaxis(data, 0, -1))
    assert np.array_equal(city.rgb, ref.rgb)
    assert city.georef.transform.almost_equals(NORTH_UP)
    rows, cols = np.mgrid[0:H, 0:W] + 0.5
    lon, lat = city.georef.pixel_to_lonlat(cols, rows)
    # independent: pyproj on the north-up grid of the same data
    lon_ref, lat_ref = centre_lonlat_pyproj(NORTH_UP, (H, W))
    assert np.abs(lon - lon_ref).max() < 1e-9 and np.abs(lat - lat_ref).max() < 1e-9
    assert city.georef.meridian_convergence(W / 2, H / 2) == pytest.approx(
        ref.georef.meridian_convergence(W / 2, H / 2), abs=1e-9
    )


def test_mirrored_mask_and_dsm_are_flipped_too(tmp_path: Path) -> None:
    data = north_up_data()
    data[:, : H // 4] = 0  # nodata along the north edge
    mirror, tf = MIRRORS["south-up"]
    image = write(tmp_path / "m.tif", np.ascontiguousarray(mirror(data)), tf, nodata=0)
    dsm = np.tile(np.arange(H, dtype=np.float32)[:, None], (1, W))[None]  # height = north row
    dsm_path = write(tmp_path / "d.tif", np.ascontiguousarray(dsm[:, ::-1]), tf)
    city = load_city(image, "34bc", dsm_path=dsm_path)
    assert city.valid is not None
    assert not city.valid[: H // 4].any() and city.valid[H // 4 :].all()
    assert city.dsm is not None
    assert np.array_equal(city.dsm, dsm[0])


def test_non_square_pixels_are_refused(tmp_path: Path) -> None:
    tf = Affine(0.25, 0, WEST, 0, -0.5, NORTH)
    with pytest.raises(GeoreferenceError) as err:
        load_city(write(tmp_path / "ns.tif", north_up_data(), tf), "34bc")
    text = str(err.value)
    assert "\n" not in text
    assert "0.25" in text and "0.5" in text
    assert "gdalwarp -tr 0.25 0.25" in text and "gsd:" in text


def test_geographic_pixels_square_in_degrees_are_not_square(tmp_path: Path) -> None:
    tf = Affine(2e-6, 0, 139.69, 0, -2e-6, 60.0)  # 60 N: half as wide as tall
    with pytest.raises(GeoreferenceError, match="non-square pixels"):
        load_city(write(tmp_path / "g.tif", north_up_data(), tf, crs="EPSG:4326"), "34bc")


def test_rotated_transform_keeps_working(tmp_path: Path) -> None:
    angle = 20.0
    tf = Affine.translation(WEST, NORTH) @ Affine.rotation(angle) @ Affine.scale(GSD, -GSD)
    data = north_up_data()
    city = load_city(write(tmp_path / "r.tif", data, tf), "34bc")
    assert np.array_equal(city.rgb, np.moveaxis(data, 0, -1))
    assert city.georef.transform.almost_equals(tf)
    lon, lat = city.georef.pixel_to_lonlat(100.5, 200.5)
    lon_ref, lat_ref = centre_lonlat_pyproj(tf, (H, W))
    assert (float(lon), float(lat)) == pytest.approx((lon_ref[200, 100], lat_ref[200, 100]))
