"""The warped read: every source kind against an independent rasterio.warp.reproject of the
source onto the recorded grid (mean abs difference <= 2 grey levels, before any JPEG)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
from affine import Affine
from numpy.typing import NDArray
from pyproj import Transformer
from rasterio.control import GroundControlPoint
from rasterio.enums import ColorInterp, Resampling
from rasterio.errors import NotGeoreferencedWarning
from rasterio.warp import reproject

from bearing_data.errors import GeoreferenceError, ImageReadError, ParameterError
from bearing_data.sources.city import NodataPolicy
from bearing_data.sources.grid import Aoi, GridRequest
from bearing_data.sources.scaling import Scale
from bearing_data.sources.warp import WarpSpec, load_warped_city

TOKYO = (139.69, 35.67)
#: Mean abs difference allowed against the independent reproject, in grey levels: the issue's
#: acceptance is 2; these smooth sources measure 0.25-0.4 (rounding), a half-pixel shift 1.
MAD_MAX = 0.75


def world(lon: NDArray[np.float64], lat: NDArray[np.float64], band: int) -> NDArray[np.float64]:
    """A smooth pattern on the ground (about 40-90 m wavelengths), in [0, 1]."""
    x, y = lon * 111_000 * np.cos(np.radians(lat)), lat * 111_000
    return 0.5 + 0.25 * np.sin(x / (7 + 3 * band) + band) + 0.25 * np.cos(y / (9 + 2 * band))


def write_tif(
    path: Path,
    crs: str,
    tf: Affine,
    size: tuple[int, int],
    *,
    count: int = 3,
    dtype: str = "uint8",
    scale: float = 255.0,
    nodata: float | None = None,
    interp: list[ColorInterp] | None = None,
    overviews: list[int] | None = None,
) -> NDArray[Any]:
    """A GeoTIFF whose pixels sample :func:`world` at their centres; returns them (bands, H, W)."""
    w, h = size
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    x, y = tf @ (cols, rows)
    lon, lat = Transformer.from_crs(crs, 4326, always_xy=True).transform(x, y)
    data = np.stack([world(lon, lat, b) * scale for b in range(count)]).astype(dtype)
    with rasterio.open(path, "w", driver="GTiff", width=w, height=h, count=count, dtype=dtype,
                       crs=crs, transform=tf, nodata=nodata) as ds:  # fmt: skip
        ds.write(data)
        if interp is not None:
            ds.colorinterp = interp
        if overviews:
            ds.build_overviews(overviews, Resampling.average)
    return data


def centred(crs: str, center: tuple[float, float], px: float, n: int) -> Affine:
    """A north-up transform of n x n pixels of size px centred on a lon/lat."""
    x, y = Transformer.from_crs(4326, crs, always_xy=True).transform(*center)
    return Affine(px, 0.0, x - n / 2 * px, 0.0, -px, y + n / 2 * px)


def expected(
    paths: list[Path], record: dict[str, Any], dtype: str = "float32"
) -> NDArray[np.float32]:
    """An independent reproject of every file onto the recorded grid (first file wins), and
    the recorded scale applied: (3, H, W) float grey levels."""
    g = record["grid"]
    out = np.full((3, g["height"], g["width"]), np.nan, np.float32)
    for p in paths:
        with rasterio.open(p) as ds:
            src = ds.read(record["bands"]).astype(np.float32)
            if ds.nodata is not None:
                src[src == ds.nodata] = np.nan
            dst = np.full(out.shape, np.nan, np.float32)
            reproject(src, dst, src_transform=ds.transform, src_crs=ds.crs, src_nodata=np.nan,
                      dst_transform=Affine(*g["transform"]), dst_crs=g["crs"], dst_nodata=np.nan,
                      resampling=Resampling[record["resampling"]])  # fmt: skip
        out = np.where(np.isnan(out), dst, out)
    if record["scale"] is not None:
        for i, (lo, hi) in enumerate(record["scale"]["ranges"]):
            out[i] = np.clip((out[i] - lo) * 255.0 / (hi - lo), 0, 255)
    return out


def assert_matches(city: Any, paths: list[Path], min_valid: float = 0.99) -> None:
    assert city.target is not None
    ref = expected(paths, city.target)
    got = np.moveaxis(city.rgb, -1, 0).astype(np.float32)
    valid = np.ones(city.rgb.shape[:2], bool) if city.valid is None else city.valid
    both = valid & np.isfinite(ref).all(axis=0)
    assert both.mean() >= min_valid
    assert np.abs(got[:, both] - ref[:, both]).mean() <= MAD_MAX
    assert_matches_lonlat(city)


def assert_matches_lonlat(city: Any) -> None:
    """The georeference is the recorded grid; block centres to lon/lat as pyproj says."""
    g = city.target["grid"]
    assert tuple(city.georef.transform)[:6] == tuple(g["transform"])
    px = np.array([256.0, 512.0]), np.array([256.0, 256.0])
    lon, lat = city.georef.pixel_to_lonlat(*px)
    a, _, c, _, e, f = g["transform"]
    x, y = a * px[0] + c, e * px[1] + f
    elon, elat = Transformer.from_crs(g["crs"], 4326, always_xy=True).transform(x, y)
    elon = (np.asarray(elon) + 180.0) % 360.0 - 180.0  # in [-180, 180), as everything written
    np.testing.assert_allclose(lon, elon, atol=1e-9)
    np.testing.assert_allclose(lat, elat, atol=1e-9)


def aoi(center: tuple[float, float], size: float = 256.0) -> Aoi:
    return Aoi(center=center, size_m=(size, size))


def test_web_mercator(tmp_path: Path) -> None:
    p = tmp_path / "merc.tif"
    write_tif(p, "EPSG:3857", centred("EPSG:3857", TOKYO, 0.6, 700), (700, 700))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert city.target is not None and city.target["crs"] == "EPSG:32654"
    assert city.target["resampling"] == "average" and city.rgb.shape == (512, 512, 3)
    assert_matches(city, [p])


def test_geographic_at_78_north(tmp_path: Path) -> None:
    c = (15.6, 78.2)
    p = tmp_path / "svalbard.tif"
    tf = Affine(2.5e-5, 0.0, c[0] - 0.01, 0.0, -5e-6, c[1] + 0.002)  # ~0.57 x 0.56 m
    write_tif(p, "EPSG:4326", tf, (800, 800))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(c), gsd=0.5)))
    assert city.georef.crs.to_epsg() == 32633
    assert_matches(city, [p])


def test_utm_south_upsampled_cubic(tmp_path: Path) -> None:
    c = (-46.63, -23.55)
    p = tmp_path / "sp.tif"
    write_tif(p, "EPSG:32723", centred("EPSG:32723", c, 0.3, 1000), (1000, 1000))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(c, 256.0), gsd=0.25)))
    assert city.target is not None and city.target["resampling"] == "cubic"
    assert city.georef.crs.to_epsg() == 32723 and city.width == 1024
    assert_matches(city, [p])


def test_mosaic_in_two_utm_zones(tmp_path: Path) -> None:
    c = (144.0, 35.0)  # the zone 54 / 55 boundary
    paths = []
    for i, (dx, dy) in enumerate([(-1, 1), (1, 1), (-1, -1), (1, -1)]):
        crs = "EPSG:32654" if dx < 0 else "EPSG:32655"
        centre = (c[0] + dx * 0.0015, c[1] + dy * 0.0012)
        paths.append(tmp_path / f"m{i}.tif")
        write_tif(paths[-1], crs, centred(crs, centre, 1.0, 320), (320, 320))
    city = load_warped_city(tuple(paths), "ab", WarpSpec(GridRequest(aoi=aoi(c, 512.0), gsd=1.0)))
    assert city.target is not None and city.target["files"][0]["name"] == "m0.tif"
    assert_matches(city, paths)


def test_vrt(tmp_path: Path) -> None:
    tf = centred("EPSG:32654", TOKYO, 0.5, 600)
    left, right = tmp_path / "l.tif", tmp_path / "r.tif"
    write_tif(left, "EPSG:32654", tf, (300, 600))
    write_tif(right, "EPSG:32654", tf @ Affine.translation(300, 0), (300, 600))
    with rasterio.open(left) as ds:
        srs = ds.crs.to_wkt()
    bands = "".join(
        f'<VRTRasterBand dataType="Byte" band="{b}">'
        + "".join(
            f'<SimpleSource><SourceFilename relativeToVRT="1">{n}</SourceFilename>'
            f'<SourceBand>{b}</SourceBand><SrcRect xOff="0" yOff="0" xSize="300" '
            f'ySize="600"/><DstRect xOff="{o}" yOff="0" xSize="300" ySize="600"/>'
            "</SimpleSource>"
            for n, o in (("l.tif", 0), ("r.tif", 300))
        )
        + "</VRTRasterBand>"
        for b in (1, 2, 3)
    )
    vrt = tmp_path / "all.vrt"
    gt = ", ".join(str(v) for v in tf.to_gdal())
    vrt.write_text(f'<VRTDataset rasterXSize="600" rasterYSize="600"><SRS>{srs}</SRS>'
                   f"<GeoTransform>{gt}</GeoTransform>{bands}</VRTDataset>")  # fmt: skip
    city = load_warped_city((vrt,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert_matches(city, [vrt])


@pytest.mark.parametrize(("dtype", "scale"), [("uint16", 10000.0), ("float32", 1.0)])
def test_16_bit_and_float(tmp_path: Path, dtype: str, scale: float) -> None:
    p = tmp_path / f"{dtype}.tif"
    data = write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600),
                     dtype=dtype, scale=scale)  # fmt: skip
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert city.target is not None and city.target["scale"]["method"] == "percentile"
    for band, (lo, hi) in zip(data, city.target["scale"]["ranges"], strict=True):
        elo, ehi = np.percentile(band, [2, 98])  # the whole source, not decimated
        assert abs(lo - elo) < 0.01 * (ehi - elo) and abs(hi - ehi) < 0.01 * (ehi - elo)
    assert_matches(city, [p])


def test_rgbn_band_selection(tmp_path: Path) -> None:
    p = tmp_path / "rgbn.tif"
    ci = ColorInterp
    write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600), count=4,
              interp=[ci.blue, ci.green, ci.red, ci.undefined])  # fmt: skip
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert city.target is not None and city.target["bands"] == [3, 2, 1]
    assert_matches(city, [p])
    spec = WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5), bands=(4, 1, 2))
    city = load_warped_city((p,), "ab", spec)
    assert city.target is not None and city.target["bands"] == [4, 1, 2]
    assert_matches(city, [p])


def test_overviews_when_downsampling(tmp_path: Path) -> None:
    p = tmp_path / "ovr.tif"
    write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.25, 1200), (1200, 1200),
              overviews=[2, 4, 8])  # fmt: skip
    spec = WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=1.0))
    city = load_warped_city((p,), "ab", spec, tile_size=128)
    assert city.target is not None and city.target["overview_levels"] == [1]  # factor 4
    assert_matches(city, [p])  # against the full-resolution source


def test_dsm_on_its_own_grid(tmp_path: Path) -> None:
    img, dsm = tmp_path / "rgb.tif", tmp_path / "dsm.tif"
    write_tif(img, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600))
    heights = write_tif(dsm, "EPSG:3857", centred("EPSG:3857", TOKYO, 1.0, 400), (400, 400),
                        count=1, dtype="float32", scale=50.0, nodata=-9999.0)  # fmt: skip
    with rasterio.open(dsm, "r+") as ds:
        heights[0, :60, :60] = -9999.0
        ds.write(heights)
    city = load_warped_city((img,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)),
                            dsm_path=dsm)  # fmt: skip
    assert city.dsm is not None and city.dsm_valid is not None
    ref = np.full(city.dsm.shape, np.nan, np.float32)
    with rasterio.open(dsm) as ds:
        reproject(rasterio.band(ds, 1), ref, dst_transform=city.georef.transform,
                  dst_crs=city.georef.crs.to_wkt(), dst_nodata=np.nan,
                  resampling=Resampling.bilinear)  # fmt: skip
    both = np.isfinite(ref) & city.dsm_valid
    assert both.mean() > 0.9 and np.isfinite(city.dsm).all()
    np.testing.assert_allclose(city.dsm[both], ref[both], atol=0.05)
    assert not city.dsm_valid[:20, :20].any()  # the nodata corner stays nodata (the mask)
    assert (city.dsm[:20, :20] == np.nanmin(ref)).all()  # flat ground for the renderers


def test_bad_inputs(tmp_path: Path) -> None:
    p, q = tmp_path / "a.tif", tmp_path / "b.tif"
    write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600))
    write_tif(q, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600), count=4)
    with pytest.raises(GeoreferenceError, match="outside the source"):
        load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi((139.8, 35.67)), gsd=0.5)))
    with pytest.raises(GeoreferenceError, match="nodata"):
        load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi((139.6915, 35.67)), gsd=0.5)))
    with pytest.raises(ParameterError, match="band 4 does not exist"):
        load_warped_city((p,), "ab", WarpSpec(GridRequest(gsd=0.5), bands=(4, 1, 2)))
    with pytest.raises(ImageReadError, match=r"4 bands, but 'a\.tif' has 3"):
        load_warped_city((p, q), "ab", WarpSpec(GridRequest(gsd=0.5)))
    with pytest.raises(ParameterError, match="needs min < max"):
        Scale.from_dict({"method": "fixed", "min": 10, "max": 10})


def test_reference_jpeg_with_sidecar(tmp_path: Path, make_reference_city: Any) -> None:
    ref = make_reference_city(tmp_path, 768, gsd=0.25)
    city = load_warped_city((ref.image,), "ab", WarpSpec(GridRequest(gsd=0.5)), tile_size=128)
    assert city.target is not None and city.target["resampling"] == "average"
    assert city.georef.crs.to_epsg() == 32654 and city.width == 384  # the source's 192 m
    valid = np.ones((384, 384), bool) if city.valid is None else city.valid
    assert valid.mean() > 0.97  # the lon/lat rectangle is turned a little on the UTM grid
    g = city.target["grid"]
    lat0, lng0 = ref.sidecar["lat"], ref.sidecar["lng"]
    dx, dy = ref.sidecar["lng_per_pixel"], ref.sidecar["lat_per_pixel"]
    src_tf = Affine(dx, 0.0, lng0 - 384 * dx, 0.0, -dy, lat0 + 384 * dy)
    dst = np.zeros((3, g["height"], g["width"]), np.float32)
    src = np.moveaxis(ref.rgb, -1, 0).astype(np.float32)
    reproject(src, dst, src_transform=src_tf, src_crs="EPSG:4326",
              dst_transform=Affine(*g["transform"]), dst_crs=g["crs"],
              resampling=Resampling.average)  # fmt: skip
    got = np.moveaxis(city.rgb, -1, 0).astype(np.float32)
    assert np.abs(got[:, valid] - dst[:, valid]).mean() <= 2.0  # a textured source


def test_source_nodata_becomes_the_validity_mask(tmp_path: Path) -> None:
    p = tmp_path / "holes.tif"
    data = write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600),
                     nodata=0.0)  # fmt: skip
    data[:, 250:350, 250:350] = 0  # a 50 m hole in the middle
    with rasterio.open(p, "r+") as ds:
        ds.write(data)
    spec = WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5))
    with pytest.raises(GeoreferenceError, match="nodata"):
        load_warped_city((p,), "ab", spec)
    city = load_warped_city((p,), "ab", spec, nodata=NodataPolicy(max_fraction=0.2))
    assert city.valid is not None
    hole = 1.0 - city.valid.mean()
    assert 0.9 * 100 * 100 / 512**2 < hole < 1.2 * 100 * 100 / 512**2
    assert_matches(city, [p], min_valid=0.95)


def write_gcp_tif(path: Path, crs: str, tf: Affine, size: tuple[int, int]) -> list[Any]:
    """A GeoTIFF without a geotransform, georeferenced by 5 GCPs lying on the affine ``tf``
    (so its true grid is known); pixels sample :func:`world` there. Returns the GCPs."""
    w, h = size
    tmp = path.with_suffix(".affine.tif")
    data = write_tif(tmp, crs, tf, size)
    spots = [(0, 0), (w, 0), (0, h), (w, h), (w / 3, h / 2)]
    gcps = [GroundControlPoint(r, c, *(tf @ (c, r))) for c, r in spots]
    with (
        warnings.catch_warnings(action="ignore", category=NotGeoreferencedWarning),  # on purpose
        rasterio.open(path, "w", driver="GTiff", width=w, height=h, count=3, dtype="uint8") as ds,
    ):
        ds.write(data)
        ds.gcps = (gcps, rasterio.crs.CRS.from_user_input(crs))
    tmp.unlink()
    return gcps


def test_gcp_source_is_warped_through_its_gcps(tmp_path: Path) -> None:
    p = tmp_path / "gcp.tif"
    tf = centred("EPSG:32654", TOKYO, 0.5, 600)
    gcps = write_gcp_tif(p, "EPSG:32654", tf, (600, 600))
    with rasterio.open(p) as ds:
        assert ds.crs is None and ds.transform.is_identity and len(ds.gcps[0]) == 5
        src = ds.read().astype(np.float32)
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert city.target is not None and city.georef.crs.to_epsg() == 32654
    g = city.target["grid"]
    for kw in ({"gcps": gcps}, {"src_transform": tf}):  # GDAL's GCP transformer, the affine
        ref = np.full((3, g["height"], g["width"]), np.nan, np.float32)
        reproject(src, ref, src_crs="EPSG:32654", dst_transform=Affine(*g["transform"]),
                  dst_crs=g["crs"], dst_nodata=np.nan,
                  resampling=Resampling[city.target["resampling"]], **kw)  # fmt: skip
        both = np.isfinite(ref).all(axis=0)
        assert both.mean() > 0.99
        got = np.moveaxis(city.rgb, -1, 0).astype(np.float32)
        assert np.abs(got[:, both] - ref[:, both]).mean() <= MAD_MAX
    # block centres to lon/lat as pyproj says, on the grid the GCPs give
    e, n = Transformer.from_crs(4326, 32654, always_xy=True).transform(*TOKYO)
    assert city.georef.transform.c == pytest.approx(e - 256 * 0.5, abs=1e-6)
    lon, lat = city.georef.pixel_to_lonlat(256.0, 256.0)
    elon, elat = Transformer.from_crs(32654, 4326, always_xy=True).transform(e, n)
    assert (float(lon), float(lat)) == pytest.approx((elon, elat), abs=1e-9)


def test_gcp_source_without_gsd_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "gcp.tif"
    write_gcp_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 600), (600, 600))
    with pytest.raises(GeoreferenceError, match=r"(?i)set gsd: \(or crs:\) in the recipe so it is"):
        load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO))))


def test_gcp_source_without_aoi_gets_its_footprint(tmp_path: Path) -> None:
    p = tmp_path / "gcp.tif"
    tf = centred("EPSG:32654", TOKYO, 0.5, 600)
    write_gcp_tif(p, "EPSG:32654", tf, (600, 600))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(gsd=0.5, crs="EPSG:32654")))
    assert city.target is not None and city.width == city.height == 512  # 600 px rounded down
    x0, y1 = tf.c + 44 * 0.5, tf.f - 44 * 0.5  # centred in the 300 m footprint
    assert tuple(city.georef.transform)[:6] == pytest.approx((0.5, 0, x0, 0, -0.5, y1))
    assert city.valid is None


def rpc_for(center: tuple[float, float], deg: float, n: int) -> Any:
    """RPCs of an n x n image on a lon/lat grid of ``deg`` degrees per pixel centred on
    ``center`` (sample = east, line = south; GDAL puts pixel (0, 0)'s centre at 0, 0)."""
    from rasterio.rpc import RPC

    zero = [0.0] * 20
    one, east, south = list(zero), list(zero), list(zero)
    one[0], east[1], south[2] = 1.0, 1.0, -1.0
    return RPC(height_off=0.0, height_scale=100.0, lat_off=center[1], lat_scale=n / 2 * deg,
               long_off=center[0], long_scale=n / 2 * deg, line_off=n / 2, line_scale=n / 2,
               samp_off=n / 2, samp_scale=n / 2, line_num_coeff=south, line_den_coeff=one,
               samp_num_coeff=east, samp_den_coeff=one)  # fmt: skip


def test_rpc_source_is_warped_through_its_rpcs(tmp_path: Path) -> None:
    n, deg = 600, 5e-6
    tf = Affine(deg, 0.0, TOKYO[0] - (n / 2 + 0.5) * deg, 0.0, -deg, TOKYO[1] + (n / 2 + 0.5) * deg)
    tmp, p = tmp_path / "affine.tif", tmp_path / "rpc.tif"
    data = write_tif(tmp, "EPSG:4326", tf, (n, n))
    rpcs = rpc_for(TOKYO, deg, n)
    with (
        warnings.catch_warnings(action="ignore", category=NotGeoreferencedWarning),  # on purpose
        rasterio.open(p, "w", driver="GTiff", width=n, height=n, count=3, dtype="uint8") as ds,
    ):
        ds.write(data)
        ds.rpcs = rpcs
    with pytest.raises(GeoreferenceError, match=r"by RPCs.*warped through its RPCs"):
        load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO))))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert city.target is not None and city.georef.crs.to_epsg() == 32654
    g = city.target["grid"]
    src = data.astype(np.float32)
    for kw in ({"rpcs": rpcs}, {"src_transform": tf}):  # GDAL's RPC transformer, the affine
        ref = np.full((3, g["height"], g["width"]), np.nan, np.float32)
        reproject(src, ref, src_crs="EPSG:4326", dst_transform=Affine(*g["transform"]),
                  dst_crs=g["crs"], dst_nodata=np.nan,
                  resampling=Resampling[city.target["resampling"]], **kw)  # fmt: skip
        both = np.isfinite(ref).all(axis=0)
        assert both.mean() > 0.99
        got = np.moveaxis(city.rgb, -1, 0).astype(np.float32)
        assert np.abs(got[:, both] - ref[:, both]).mean() <= MAD_MAX
    assert_matches_lonlat(city)
    whole = load_warped_city((p,), "ab", WarpSpec(GridRequest(gsd=0.5)))  # the footprint:
    assert (whole.width, whole.height) == (512, 512) and whole.valid is None  # 271 x 333 m


@pytest.mark.parametrize(
    ("name", "tf"),
    [  # UTM pixels around Tokyo, 800 x 800 px, each way a source can be laid out
        ("mirrored rows", Affine(0.5, 0.0, -200.0, 0.0, 0.5, -200.0)),
        ("mirrored columns", Affine(-0.5, 0.0, 200.0, 0.0, -0.5, 200.0)),
        ("rotated 20 deg", Affine.rotation(20.0) @ Affine(0.5, 0.0, -200.0, 0.0, -0.5, 200.0)),
        ("non-square 0.5 x 0.35 m", Affine(0.5, 0.0, -200.0, 0.0, -0.35, 140.0)),
    ],
)
def test_mirrored_rotated_and_non_square_sources_are_warped(
    tmp_path: Path, name: str, tf: Affine
) -> None:
    e, n = Transformer.from_crs(4326, 32654, always_xy=True).transform(*TOKYO)
    p = tmp_path / "odd.tif"
    write_tif(p, "EPSG:32654", Affine.translation(e, n) @ tf, (800, 800))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO, 200.0), gsd=0.5)))
    assert city.georef.transform.e < 0 < city.georef.transform.a  # north-up, square
    assert city.georef.transform.a == -city.georef.transform.e == 0.5
    assert_matches(city, [p])


def test_non_square_pixels_without_gsd_are_refused(tmp_path: Path) -> None:
    p = tmp_path / "rect.tif"
    e, n = Transformer.from_crs(4326, 32654, always_xy=True).transform(*TOKYO)
    write_tif(p, "EPSG:32654", Affine(0.5, 0.0, e - 200, 0.0, -0.35, n + 140), (800, 800))
    for crs in (None, "source"):
        with pytest.raises(GeoreferenceError, match=r"non-square pixels.*or set gsd:"):
            load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO, 200.0), crs=crs)))


FIJI = (179.9995, -17.0)  # a source centred 50 m west of the antimeridian


def test_utm_source_across_the_antimeridian(tmp_path: Path) -> None:
    p = tmp_path / "fiji.tif"
    write_tif(p, "EPSG:32760", centred("EPSG:32760", FIJI, 0.5, 800), (800, 800))
    city = load_warped_city((p,), "ab", WarpSpec(GridRequest(gsd=0.5)))  # the footprint
    assert city.georef.crs.to_epsg() == 32760 and city.width == 768
    lon, _ = city.georef.pixel_to_lonlat([0.0, 767.0], [384.0, 384.0])
    assert lon[0] > 179.99 and -180.0 <= lon[1] < -179.99  # both sides, normalised
    assert_matches(city, [p])


@pytest.mark.parametrize("crs", ["utm", "EPSG:4326"])
def test_lonlat_source_and_aoi_across_the_antimeridian(tmp_path: Path, crs: str) -> None:
    p = tmp_path / "dateline.tif"
    deg = 5e-6  # ~0.53 x 0.55 m at 17 S
    tf = Affine(deg, 0.0, 179.998, 0.0, -deg, -16.998)  # the file's longitudes pass 180
    write_tif(p, "EPSG:4326", tf, (800, 800))
    bounds = {"bounds": [179.9991, -17.0005, -179.9995, -16.9995]}  # west > east: across
    spec = WarpSpec(GridRequest(aoi=Aoi.from_dict(bounds), gsd=0.5, crs=crs))
    city = load_warped_city((p,), "ab", spec)
    assert city.target is not None and city.target["aoi"]["bounds"][2] == -179.9995
    if crs == "utm":  # the zone of the AOI centre, 179.9998
        assert city.georef.crs.to_epsg() == 32760
    lon, _ = city.georef.pixel_to_lonlat(np.arange(city.width) + 0.5, city.height / 2)
    assert lon.min() >= -180.0 and lon.max() < 180.0
    assert lon[0] > 179.998 and -180.0 <= lon[-1] < -179.998  # both sides of it
    assert_matches(city, [p])
    whole = load_warped_city((p,), "ab", WarpSpec(GridRequest(gsd=0.5, crs=crs)))
    assert whole.valid is None  # the footprint (centre 180.0 = -180.0: UTM zone 1)
    assert crs != "utm" or whole.georef.crs.to_epsg() == 32701
    assert_matches(whole, [p])


def test_scale_measured_once_per_source(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from bearing_data.sources import scaling

    p = tmp_path / "u16.tif"
    write_tif(p, "EPSG:32654", centred("EPSG:32654", TOKYO, 0.5, 900), (900, 900),
              dtype="uint16", scale=10000.0)  # fmt: skip
    reads: list[Path] = []
    sample = scaling._sample
    monkeypatch.setattr(
        scaling, "_sample", lambda path, bands: reads.append(path) or sample(path, bands)
    )
    east = (TOKYO[0] + 0.0008, TOKYO[1])  # two cities of one source, ~72 m apart
    cities = [load_warped_city((p,), c, WarpSpec(GridRequest(aoi=aoi(at), gsd=0.5)))
              for c, at in (("ab", TOKYO), ("cd", east))]  # fmt: skip
    assert reads == [p]
    assert cities[0].target is not None and cities[1].target is not None
    assert cities[0].target["scale"] == cities[1].target["scale"]
    assert not np.array_equal(cities[0].rgb, cities[1].rgb)
    p.write_bytes(p.read_bytes() + b"\0")  # a changed file is measured again
    load_warped_city((p,), "ab", WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5)))
    assert reads == [p, p]


def test_an_alpha_band_becomes_the_validity_mask(tmp_path: Path) -> None:
    p = tmp_path / "rgba.tif"
    tf = centred("EPSG:32654", TOKYO, 0.5, 600)
    rgb = [ColorInterp.red, ColorInterp.green, ColorInterp.blue, ColorInterp.alpha]
    data = write_tif(p, "EPSG:32654", tf, (600, 600), count=4, interp=rgb)
    data[3] = 255
    data[3, :, :100] = 0  # the west 50 m transparent
    with rasterio.open(p, "r+") as ds:
        ds.write(data)
    spec = WarpSpec(GridRequest(aoi=aoi(TOKYO), gsd=0.5, crs="source"))
    city = load_warped_city((p,), "ab", spec, nodata=NodataPolicy(max_fraction=0.2))
    assert city.valid is not None and city.target is not None
    g = city.target["grid"]
    alpha = np.zeros((g["height"], g["width"]), np.uint8)  # the alpha put on the grid by GDAL
    reproject(data[3], alpha, src_transform=tf, src_crs="EPSG:32654",
              dst_transform=Affine(*g["transform"]), dst_crs=g["crs"],
              resampling=Resampling.nearest)  # fmt: skip
    assert (city.valid == (alpha > 0)).mean() > 0.995
    assert_matches(city, [p], min_valid=0.85)
