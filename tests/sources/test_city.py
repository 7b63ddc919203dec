"""City ingestion: nodata from GeoTIFF values and alpha, fit policies, geographic GeoTIFFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rasterio
from affine import Affine
from pyproj import CRS

from bearing_data.errors import ParameterError
from bearing_data.sources.city import FitPolicy, NodataPolicy, load_city, write_geotiff
from bearing_data.sources.georef import Georeference


def write(path: Path, data: np.ndarray, crs: str, transform: Affine, **extra: object) -> Path:
    with rasterio.open(path, "w", driver="GTiff", width=data.shape[2], height=data.shape[1],
                       count=data.shape[0], dtype="uint8", crs=crs, transform=transform,
                       **extra) as ds:  # fmt: skip
        ds.write(data)
    return path


UTM = Affine(0.25, 0, 380000, 0, -0.25, 3950000)


def test_nodata_value_becomes_invalid_mask(tmp_path: Path) -> None:
    data = np.full((3, 512, 512), 120, np.uint8)
    data[:, :, :100] = 0
    city = load_city(write(tmp_path / "c.tif", data, "EPSG:32654", UTM, nodata=0), "34bc")
    assert city.valid is not None
    assert not city.valid[:, :100].any()
    assert city.valid[:, 100:].all()
    assert city.nodata_fraction == pytest.approx(100 / 512)


def test_alpha_band_is_the_mask(tmp_path: Path) -> None:
    data = np.full((4, 512, 512), 90, np.uint8)
    data[3] = 255
    data[3, 400:] = 0
    city = load_city(write(tmp_path / "a.tif", data, "EPSG:32654", UTM), "34bc")
    assert city.rgb.shape == (512, 512, 3)
    assert city.valid is not None
    assert city.valid[:400].all()
    assert not city.valid[400:].any()


def test_internal_mask_band_is_the_mask(tmp_path: Path) -> None:
    """A GDAL mask band (no nodata value, no alpha) is read too: only an image without any
    of the three skips reading the mask."""
    data = np.full((3, 512, 512), 60, np.uint8)
    path = write(tmp_path / "m.tif", data, "EPSG:32654", UTM)
    mask = np.full((512, 512), 255, np.uint8)
    mask[:50] = 0
    with rasterio.Env(GDAL_TIFF_INTERNAL_MASK=True), rasterio.open(path, "r+") as ds:
        ds.write_mask(mask)
    city = load_city(path, "34bc")
    assert city.valid is not None
    assert not city.valid[:50].any()
    assert city.valid[50:].all()


def test_full_image_without_nodata_has_no_mask(tmp_path: Path) -> None:
    data = np.full((3, 512, 512), 7, np.uint8)  # dark, but not nodata unless asked
    city = load_city(write(tmp_path / "d.tif", data, "EPSG:32654", UTM), "34bc")
    assert city.valid is None
    dark = load_city(tmp_path / "d.tif", "34bc", nodata=NodataPolicy(black_border=True))
    assert dark.valid is not None
    assert not dark.valid.any()


def test_crop_centred_and_square(tmp_path: Path) -> None:
    data = np.zeros((3, 600, 900), np.uint8)
    data[0] = np.arange(900, dtype=np.int64)[None, :] % 256
    path = write(tmp_path / "r.tif", data, "EPSG:32654", UTM)
    with pytest.raises(ParameterError, match="not a multiple of the tile size"):
        load_city(path, "34bc")
    city = load_city(path, "34bc", fit=FitPolicy(fit="crop"))
    assert (city.width, city.height, city.crop_offset) == (768, 512, (66, 44))
    assert city.rgb[0, 0, 0] == 66
    x, y = city.georef.pixel_to_crs(0.0, 0.0)
    assert (float(x), float(y)) == (380000 + 66 * 0.25, 3950000 - 44 * 0.25)
    square = load_city(path, "34bc", fit=FitPolicy(fit="crop", shape="square"))
    assert (square.width, square.height, square.crop_offset) == (512, 512, (194, 44))
    with pytest.raises(ParameterError, match="not square"):
        load_city(path, "34bc", fit=FitPolicy(fit="error", shape="square"))


def test_geographic_geotiff(tmp_path: Path) -> None:
    tf = Affine(2.45e-6, 0, 139.69, 0, -2.0e-6, 35.68)  # square on the ground (0.22 m)
    city = load_city(
        write(tmp_path / "g.tif", np.full((3, 512, 512), 50, np.uint8), "EPSG:4326", tf), "34bc"
    )
    assert city.georef.is_geographic
    lon, lat = city.georef.pixel_to_lonlat(256.0, 256.0)
    assert (float(lon), float(lat)) == pytest.approx((139.69 + 256 * 2.45e-6, 35.68 - 256 * 2.0e-6))
    mx, my = city.georef.meters_per_pixel()
    assert mx == pytest.approx(2.45e-6 * 90_540, rel=2e-3)  # metres per degree lon at 35.68 N
    assert my == pytest.approx(2.0e-6 * 110_950, rel=2e-3)
    assert city.georef.meridian_convergence(256, 256) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(
    ("bands", "interleave"), [(3, "pixel"), (3, "band"), (4, "pixel"), (1, "band")]
)
def test_pixels_are_the_bands_rasterio_reads(tmp_path: Path, bands: int, interleave: str) -> None:
    """The city is read straight into (H, W, 3); the expected pixels are rasterio's own
    band-first read, reordered by numpy (grey repeated into the three channels)."""
    rng = np.random.default_rng(bands)
    data = rng.integers(0, 256, (bands, 512, 768), dtype=np.uint8)
    if bands == 4:
        data[3] = 255  # an alpha band that marks every pixel valid
    path = write(tmp_path / "p.tif", data, "EPSG:32654", UTM, tiled=True, interleave=interleave)
    with rasterio.open(path) as ds:
        read = ds.read()
    want = np.moveaxis(read[:3] if bands >= 3 else np.repeat(read, 3, axis=0), 0, -1)
    city = load_city(path, "34bc")
    assert city.rgb.flags.c_contiguous
    assert np.array_equal(city.rgb, want)


def _one_call_write(path: Path, arr: np.ndarray, georef: Georeference, **extra: object) -> None:
    """What write_geotiff wrote before it went one row of tiles at a time: the whole array in
    one rasterio call, with the same profile."""
    arr = arr if arr.ndim == 3 else arr[:, :, None]
    with rasterio.open(path, "w", driver="GTiff", width=georef.width, height=georef.height,
                       count=arr.shape[2], dtype=arr.dtype.name, crs=georef.crs.to_wkt(),
                       transform=georef.transform, tiled=True, blockxsize=256, blockysize=256,
                       compress="deflate", zlevel=1, predictor=2 if arr.dtype.kind in "ui" else 3,
                       nodata=extra.get("nodata")) as ds:  # fmt: skip
        ds.write(np.moveaxis(arr, -1, 0))
        valid = extra.get("valid")
        if isinstance(valid, np.ndarray):
            ds.write_mask(valid.astype(np.uint8) * 255)


@pytest.mark.parametrize("kind", ["rgb", "rgb-mask", "dsm"])
def test_geotiff_written_by_tile_rows_is_the_one_call_file(tmp_path: Path, kind: str) -> None:
    rng = np.random.default_rng(7)
    h, w = 600, 520  # neither a multiple of the 256 px tiles
    georef = Georeference(CRS.from_epsg(32654), UTM, w, h)
    extra: dict[str, object] = {}
    if kind == "dsm":
        arr: np.ndarray = rng.normal(30.0, 5.0, (h, w)).astype(np.float32)
        extra["nodata"] = -9999.0
    else:
        arr = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    if kind == "rgb-mask":
        valid = np.ones((h, w), bool)
        valid[:, :37] = False
        extra["valid"] = valid
    write_geotiff(tmp_path / "ours.tif", arr, georef, **extra)  # type: ignore[arg-type]
    _one_call_write(tmp_path / "one.tif", arr, georef, **extra)
    assert (tmp_path / "ours.tif").read_bytes() == (tmp_path / "one.tif").read_bytes()
