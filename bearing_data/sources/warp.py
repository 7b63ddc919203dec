"""The windowed, warped read: any source raster (one file, a mosaic of files in any CRSs, or a
GDAL VRT) put onto a city's :class:`~bearing_data.sources.grid.TargetGrid`.

Each file is read through a rasterio ``WarpedVRT`` whose output is the target grid, so GDAL's
warper reads only the source blocks the grid needs, chunk by chunk: memory is bounded by the
city, never by the source. When downsampling, the source is opened at the overview level that
gdalwarp's ``-ovr AUTO`` would pick (the coarsest overview still at least as fine as the target,
via rasterio's ``overview_level``). Mosaic files are warped one after the other onto the grid;
the first file that has a valid pixel gives it. Nodata, masks and pixels outside every file
end up in the validity mask.

A file georeferenced by GCPs or RPCs (no geotransform) is warped through GDAL's own GCP
(polynomial) or RPC transformer instead, via ``rasterio.warp.reproject`` from the open file
(GDAL still reads it chunk by chunk); its extent and ground GSD come from an affine fitted to
those points. It needs ``gsd`` or ``crs`` in the recipe (the grid is then asked for, not guessed).
Without ``gsd``, non-square source pixels are refused (the size to resample to is not known);
a lon/lat file whose longitudes pass +-180 is warped with PROJ's ``+lon_wrap`` around its centre.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import rasterio
from affine import Affine
from numpy.typing import NDArray
from pyproj import CRS
from rasterio.control import GroundControlPoint
from rasterio.enums import ColorInterp, Resampling
from rasterio.errors import NotGeoreferencedWarning, RasterioError
from rasterio.transform import RPCTransformer, from_gcps
from rasterio.vrt import WarpedVRT
from rasterio.warp import reproject

from bearing_data.errors import GeoreferenceError, ImageReadError, ParameterError
from bearing_data.io.codecs import hash_file
from bearing_data.sources.city import (
    GDAL_THREADS,
    CityImage,
    NodataPolicy,
    QueryImage,
    check_square_pixels,
    control_points,
    refuse_control_points,
)
from bearing_data.sources.city import _black_border_mask as black_border_mask
from bearing_data.sources.city import _plain_georeference as plain_georeference
from bearing_data.sources.georef import WGS84, Georeference
from bearing_data.sources.grid import GridRequest, SourceExtent, TargetGrid, overlaps, target_grid
from bearing_data.sources.scaling import Scale, band_ranges, to_uint8

__all__ = [
    "RESAMPLING",
    "WarpSpec",
    "load_warped_city",
    "open_raster",
    "read_onto_grid",
    "reproject_dsm",
    "source_extent",
    "warp_query",
    "warp_sources",
]

#: rasterio Resampling names the recipe's ``resampling`` may take.
RESAMPLING = ("nearest", "bilinear", "cubic", "cubic_spline", "lanczos", "average", "mode",
              "max", "min", "med", "q1", "q3")  # fmt: skip


@dataclass(frozen=True)
class WarpSpec:
    """How a file city is put onto a metric grid: the grid request, resampling (None = cubic
    when upsampling, average when downsampling), bands (None = by colour interpretation) and
    the scale of non-8-bit sources (None = 2-98 % percentiles for them, none for 8-bit)."""

    grid: GridRequest = field(default_factory=GridRequest)
    resampling: str | None = None
    bands: tuple[int, int, int] | None = None
    scale: Scale | None = None

    def to_recipe(self) -> dict[str, Any]:
        """The recipe keys this spec was read from (for the manifest's resolved recipe)."""
        g = self.grid
        keys: dict[str, Any] = {
            "aoi": None if g.aoi is None else g.aoi.to_record(),
            "gsd": g.gsd,
            "crs": g.crs,
            "resampling": self.resampling,
            "bands": None if self.bands is None else list(self.bands),
            "scale": None if self.scale is None else self.scale.to_recipe(),
        }
        return {k: v for k, v in keys.items() if v is not None}


def _reason(exc: RasterioError) -> str:
    cause = exc.__cause__
    text = str(cause) if cause is not None and "previous exception" in str(exc) else str(exc)
    return (text.strip().splitlines() or [type(exc).__name__])[0]


def open_raster(path: Path, **kw: Any) -> Any:
    """A rasterio dataset, with missing files and GDAL errors as one-line image errors."""
    if not path.is_file():
        raise ImageReadError(path, "no such file", "check the path in the recipe")
    try:
        with warnings.catch_warnings():  # a JPEG with a sidecar has no georeference of its own
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            return rasterio.open(path, **kw)
    except RasterioError as exc:
        raise ImageReadError(path, _reason(exc)) from exc


def _georeference(ds: Any, path: Path) -> tuple[CRS, Affine]:
    """A file's CRS and transform: its own, else (a JPEG/PNG, a GeoTIFF without CRS) from its
    reference sidecar or reference file name, as :func:`sources.city.load_city` reads them."""
    if ds.crs:
        return CRS.from_wkt(ds.crs.to_wkt()), ds.transform
    if control_points(ds) is not None:
        return _fitted_georeference(ds, path)
    georef, _ = plain_georeference(path, ds.width, ds.height)
    return georef.crs, georef.transform


def _fitted_georeference(ds: Any, path: Path) -> tuple[CRS, Affine]:
    """The affine best fitting a GCP or RPC source (its GCPs, or its RPCs at the corners and
    centre at height 0, GDAL's default): for its extent and ground GSD only."""
    if ds.gcps[0]:
        gcps, crs = ds.gcps
        if crs is None:
            raise GeoreferenceError(
                f"image '{path.name}' has GCPs but no CRS for them",
                "assign the GCPs' CRS (gdal_edit.py -a_srs EPSG:nnnn)",
            )
        return CRS.from_wkt(crs.to_wkt()), from_gcps(gcps)
    rows = [0.0, 0.0, ds.height, ds.height, ds.height / 2]
    cols = [0.0, ds.width, 0.0, ds.width, ds.width / 2]
    with RPCTransformer(ds.rpcs) as rpc:
        xs, ys = rpc.xy(rows, cols, zs=[0.0] * 5, offset="ul")
    pts = [GroundControlPoint(r, c, x, y) for r, c, x, y in zip(rows, cols, xs, ys, strict=True)]
    return WGS84, from_gcps(pts)


def _corner_bounds(tf: Affine, width: int, height: int) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of an image's four corners (rotated or mirrored transforms too)."""
    xs, ys = zip(*(tf @ (c, r) for c in (0, width) for r in (0, height)), strict=True)
    return min(xs), min(ys), max(xs), max(ys)


def source_extent(paths: tuple[Path, ...]) -> tuple[SourceExtent, int, str, list[SourceExtent]]:
    """The union extent of the files (in the first file's CRS), their band count and dtype,
    and each file's own extent; refuses files whose band counts differ."""
    first: SourceExtent | None = None
    each: list[SourceExtent] = []
    count, dtype, bounds = 0, "", [np.inf, np.inf, -np.inf, -np.inf]
    for path in paths:
        with open_raster(path) as ds:
            crs, tf = _georeference(ds, path)
            box = _corner_bounds(tf, ds.width, ds.height)
            ext = SourceExtent(crs, box, tf, ds.width, ds.height)
            each.append(ext)
            if first is None:
                first, count, dtype = ext, ds.count, ds.dtypes[0]
            elif ds.count != count:
                raise ImageReadError(
                    path,
                    f"{ds.count} bands, but '{paths[0].name}' has {count}",
                    "give mosaic files with the same bands",
                )
            b = ext.bounds_in(first.crs)
            if first.crs.is_geographic:  # the turn of longitude nearest the first file
                turn = 360.0 * round((first.bounds[0] - b[0]) / 360.0)
                b = (b[0] + turn, b[1], b[2] + turn, b[3])
            bounds = [min(bounds[0], b[0]), min(bounds[1], b[1]),
                      max(bounds[2], b[2]), max(bounds[3], b[3])]  # fmt: skip
    assert first is not None
    union = SourceExtent(first.crs, tuple(bounds), first.transform, first.width, first.height)  # type: ignore[arg-type]
    return union, count, dtype, each


def choose_bands(path: Path, count: int, bands: tuple[int, int, int] | None) -> tuple[int, ...]:
    """The 1-based bands that become R, G, B: as asked, else by colour interpretation, else
    1, 2, 3 (a one-band source is grey: 1, 1, 1)."""
    if bands is not None:
        bad = [b for b in bands if not 1 <= b <= count]
        if bad:
            raise ParameterError(
                f"bands {list(bands)}: band {bad[0]} does not exist in '{path.name}' "
                f"({count} bands)",
                f"give bands between 1 and {count}",
            )
        return bands
    with open_raster(path) as ds:
        interp = list(ds.colorinterp)
    wanted = (ColorInterp.red, ColorInterp.green, ColorInterp.blue)
    if all(c in interp for c in wanted):
        return tuple(interp.index(c) + 1 for c in wanted)
    return (1, 2, 3) if count >= 3 else (1, 1, 1)


def overview_level(path: Path, ratio: float) -> int | None:
    """The overview to read for a target ``ratio`` times coarser than the source (gdalwarp's
    ``-ovr AUTO``: the coarsest overview at most that coarse); None = full resolution."""
    with open_raster(path) as ds:
        factors = ds.overviews(1) if ds.crs else []  # sidecar and GCP/RPC: full resolution
    usable = [i for i, f in enumerate(factors) if f <= ratio * (1 + 1e-6)]
    return usable[-1] if usable else None


def _reproject_tied(
    src: Any, grid: TargetGrid, bands: tuple[int, ...], resampling: Resampling
) -> NDArray[np.float32]:
    """A GCP or RPC file warped onto the grid through GDAL's GCP or RPC transformer: (bands,
    H, W) float32, NaN where the file has no valid pixel."""
    dst = np.full((len(bands), grid.height, grid.width), np.nan, np.float32)
    reproject(rasterio.band(src, list(bands)), dst, rpcs=None if src.gcps[0] else src.rpcs,
              dst_transform=grid.transform, dst_crs=grid.crs.to_wkt(), dst_nodata=np.nan,
              resampling=resampling, num_threads=os.cpu_count() or 1)  # fmt: skip
    return dst


def _wrapped_crs(crs: CRS, tf: Affine, width: int, height: int) -> str | None:
    """A lon/lat source whose longitudes pass +-180, as a CRS whose longitudes wrap around its
    centre (PROJ ``+lon_wrap``): GDAL's warper would otherwise look for the pixels east of the
    antimeridian at -180 and find none. None for every other source."""
    if not crs.is_geographic:
        return None
    x0, _, x1, _ = _corner_bounds(tf, width, height)
    if x0 >= -180.0 and x1 <= 180.0:
        return None
    with warnings.catch_warnings():  # a lon/lat CRS loses nothing the warp needs
        warnings.simplefilter("ignore", UserWarning)
        proj = crs.to_proj4()
    return f"{proj} +lon_wrap={(x0 + x1) / 2:.12g}"


def _warped(src: Any, path: Path, grid: TargetGrid, resampling: Resampling, **kw: Any) -> Any:
    """A WarpedVRT of an open file whose output is the grid (with the sidecar georeference
    of a file that has none of its own)."""
    if not src.crs:
        crs, tf = _georeference(src, path)
        kw.update(src_crs=crs.to_wkt(), src_transform=tf)
    else:
        crs, tf = CRS.from_wkt(src.crs.to_wkt()), src.transform
    wrapped = _wrapped_crs(crs, tf, src.width, src.height)
    if wrapped is not None:
        kw["src_crs"] = wrapped
    return WarpedVRT(src, crs=grid.crs.to_wkt(), transform=grid.transform, width=grid.width,
                     height=grid.height, resampling=resampling, **kw)  # fmt: skip


def read_onto_grid(
    path: Path,
    grid: TargetGrid,
    bands: tuple[int, ...],
    resampling: str,
    *,
    overview: int | None = None,
) -> tuple[NDArray[Any], NDArray[np.bool_]]:
    """One file warped onto the grid: (bands, H, W) pixels in the source's type, and where
    they are valid (inside the file, not nodata, not masked).

    The validity is the warper's alpha band, read in the same call as the pixels: one warp
    pass (a separate mask read, from the nodata value or the alpha, warps everything again)."""
    kw = {} if overview is None else {"overview_level": overview}
    try:
        with rasterio.Env(GDAL_NUM_THREADS=GDAL_THREADS.get()), open_raster(path, **kw) as src:
            if control_points(src) is not None:
                return _tied_pixels(_reproject_tied(src, grid, bands, Resampling[resampling]),
                                    src.dtypes[0])  # fmt: skip
            add_alpha = ColorInterp.alpha not in src.colorinterp
            with _warped(src, path, grid, Resampling[resampling], add_alpha=add_alpha) as vrt:
                alpha = list(vrt.colorinterp).index(ColorInterp.alpha) + 1  # added, or the source's
                both = vrt.read([*bands, alpha])
                data, valid = both[:-1], both[-1] > 0
    except RasterioError as exc:
        raise ImageReadError(path, _reason(exc)) from exc
    if data.dtype.kind == "f":
        valid &= np.isfinite(data).all(axis=0)
    return data, valid


def _tied_pixels(data: NDArray[np.float32], dtype: str) -> tuple[NDArray[Any], NDArray[np.bool_]]:
    """Warped float pixels and their validity; 8-bit sources rounded back to 8 bits."""
    valid = np.asarray(np.isfinite(data).all(axis=0), dtype=bool)
    if dtype != "uint8":
        return data, valid
    return np.clip(np.rint(np.nan_to_num(data)), 0, 255).astype(np.uint8), valid


def check_tied(paths: tuple[Path, ...], request: GridRequest) -> None:
    """Refuse a GCP or RPC file when the grid is not asked for (no ``gsd`` and no ``crs``)."""
    if request.gsd is not None or request.crs is not None:
        return
    for path in paths:
        with open_raster(path) as ds:
            kind = control_points(ds)
        if kind is not None:
            raise refuse_control_points(path, kind)


def warp_sources(
    paths: tuple[Path, ...], spec: WarpSpec, tile_size: int
) -> tuple[NDArray[np.uint8], NDArray[np.bool_], TargetGrid, dict[str, Any]]:
    """The files put onto the city's target grid as 8-bit RGB, with their validity mask, the
    grid, and the record of how (grid, crs, gsd, resampling, overview, bands, scale, files)."""
    check_tied(paths, spec.grid)
    extent, count, dtype, each = source_extent(paths)
    if spec.grid.gsd is None:  # with gsd set, non-square pixels are resampled square
        for path, ext in zip(paths, each, strict=True):
            check_square_pixels(Georeference(ext.crs, ext.transform, ext.width, ext.height), path)
    grid = target_grid(spec.grid, extent, tile_size)
    rgb, valid, read = _warp_onto(paths, grid, spec, extent, count, dtype, each)
    record = {
        "grid": grid.to_record(),
        "crs": grid.crs.to_string(),
        "crs_choice": spec.grid.crs_choice,
        "gsd": spec.grid.gsd if spec.grid.gsd is not None else extent.ground_gsd,
        "ground_gsd_m": read.pop("ground_gsd_m"),
        "resampling": read["resampling"],
        "overview_levels": read["overview_levels"],
        "aoi": None if spec.grid.aoi is None else spec.grid.aoi.to_record(),
        **{k: read[k] for k in ("bands", "source_dtype", "scale", "files")},
    }
    return rgb, valid, grid, record


def _warp_onto(
    paths: tuple[Path, ...],
    grid: TargetGrid,
    spec: WarpSpec,
    extent: SourceExtent,
    count: int,
    dtype: str,
    each: list[SourceExtent],
) -> tuple[NDArray[np.uint8], NDArray[np.bool_], dict[str, Any]]:
    """The files (``each``: their extents) warped onto a given grid as 8-bit RGB, with their
    validity mask and the record of the read (ground gsd, resampling, overviews, bands,
    source dtype, scale, files)."""
    bands = choose_bands(paths[0], count, spec.bands)
    ground = grid.georeference().gsd
    ratio = ground / extent.ground_gsd
    resampling = spec.resampling or ("average" if ratio > 1 + 1e-6 else "cubic")
    scale = spec.scale or (None if dtype == "uint8" else Scale("percentile"))
    ranges = None if scale is None else band_ranges(paths, bands, scale)
    out = np.zeros((3, grid.height, grid.width), np.uint8)
    valid = np.zeros((grid.height, grid.width), bool)
    levels: list[int | None] = []
    for path, ext in zip(paths, each, strict=True):
        if not overlaps(grid.bounds, ext.bounds_in(grid.crs), geographic=grid.crs.is_geographic):
            levels.append(None)  # a mosaic file away from this city: not opened
            continue
        level = overview_level(path, ratio) if ratio > 1 + 1e-6 else None
        levels.append(level)
        data, ok = read_onto_grid(path, grid, bands, resampling, overview=level)
        pixels = data if ranges is None else to_uint8(data, ranges)
        take = ok & ~valid
        np.copyto(out, pixels, where=take)  # not out[:, take] = ...: a fancy index is 20x slower
        valid |= take
    record = {
        "ground_gsd_m": ground,
        "resampling": resampling,
        "overview_levels": levels,
        "bands": list(bands),
        "source_dtype": dtype,
        "scale": None if scale is None else scale.to_record(ranges),
        "files": [dict(file_record(p, p.stat().st_size, p.stat().st_mtime_ns)) for p in paths],
    }
    return np.ascontiguousarray(np.moveaxis(out, 0, -1)), valid, record


def warp_query(
    paths: tuple[Path, ...],
    georef: Georeference,
    spec: WarpSpec,
    city_id: str,
    nodata: NodataPolicy | None = None,
) -> QueryImage:
    """A city's second epoch: the files put onto the city's own grid (``georef``: its CRS,
    transform and size, a target grid or the native one) by the same read as the city image.
    Refuses a query whose nodata share on the city (outside the files, nodata, masked)
    exceeds ``nodata.max_fraction``."""
    nodata = nodata or NodataPolicy()
    grid = TargetGrid(georef.crs, georef.transform, georef.width, georef.height)
    extent, count, dtype, each = source_extent(paths)
    inside = overlaps(grid.bounds, extent.bounds_in(grid.crs), geographic=grid.crs.is_geographic)
    share, rgb, valid, read = 1.0, None, None, dict[str, Any]()
    if inside:
        rgb, valid, read = _warp_onto(paths, grid, spec, extent, count, dtype, each)
        if nodata.black_border:
            border = black_border_mask(rgb, nodata.black_threshold)
            if border is not None:
                valid &= border
        share = float(1.0 - valid.mean())
    if not inside or share > nodata.max_fraction or rgb is None or valid is None:
        raise GeoreferenceError(
            f"the query image of city '{city_id}' ('{paths[0].name}') does not cover the city: "
            f"{share:.1%} of it is nodata or outside the query, more than nodata.max_fraction "
            f"{nodata.max_fraction:g}",
            "give a query image of the same ground as the city's image, or raise "
            "nodata.max_fraction",
        )
    read.pop("ground_gsd_m")
    record = {"kind": "file", **read, "nodata_fraction": share}
    return QueryImage(rgb, None if valid.all() else valid, record)


def fill_dsm(
    dsm: NDArray[np.float32], path: Path, record: dict[str, Any]
) -> tuple[NDArray[np.float32], NDArray[np.bool_] | None]:
    """Heights the renderers can ray-cast (nodata filled with the lowest valid height: flat
    ground) and where the DSM had heights (None: everywhere), written as the DSM's mask."""
    valid = np.isfinite(dsm)
    if valid.all():
        return dsm, None
    if not valid.any():
        raise GeoreferenceError(
            f"DSM '{path.name}' has no heights on the city's grid",
            "give a DSM that covers the city (or none)",
        )
    record["filled_with_m"] = floor = float(dsm[valid].min())
    return np.where(valid, dsm, np.float32(floor)).astype(np.float32), valid


@lru_cache(maxsize=256)
def file_record(path: Path, size: int, mtime_ns: int) -> dict[str, Any]:
    """A source file by name, size and sha256, hashed once per process for the many cities
    cut from one large file (``size`` and ``mtime_ns`` key the cache)."""
    return {"name": path.name, "size": size, "sha256": hash_file(path)}


def reproject_dsm(path: Path, grid: TargetGrid) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """A DSM on any grid and CRS reprojected bilinearly onto the city grid; nodata (and
    everything outside the DSM) becomes NaN. Returns it with its record."""
    try:
        with open_raster(path) as src:
            nodata = src.nodata
            if control_points(src) is not None:
                dsm = _reproject_tied(src, grid, (1,), Resampling.bilinear)[0]
            else:
                with _warped(src, path, grid, Resampling.bilinear, dtype="float32",
                             nodata=np.nan) as vrt:  # fmt: skip
                    dsm = vrt.read(1).astype(np.float32)
    except RasterioError as exc:
        raise ImageReadError(path, _reason(exc)) from exc
    st = path.stat()
    record = {**file_record(path, st.st_size, st.st_mtime_ns), "resampling": "bilinear",
              "source_nodata": nodata, "nodata_fraction": float(np.isnan(dsm).mean())}  # fmt: skip
    return dsm, record


def load_warped_city(
    paths: tuple[Path, ...],
    city_id: str,
    spec: WarpSpec,
    *,
    tile_size: int = 256,
    nodata: NodataPolicy | None = None,
    dsm_path: Path | None = None,
) -> CityImage:
    """A city cut from the files onto its target grid (with its DSM reprojected there);
    refuses an AOI whose nodata share exceeds ``nodata.max_fraction``."""
    nodata = nodata or NodataPolicy()
    rgb, valid, grid, record = warp_sources(paths, spec, tile_size)
    if nodata.black_border:
        border = black_border_mask(rgb, nodata.black_threshold)
        if border is not None:
            valid &= border
    share = float(1.0 - valid.mean())
    if spec.grid.aoi is not None and share > nodata.max_fraction:
        raise GeoreferenceError(
            f"the AOI of city '{city_id}' is {share:.1%} nodata (outside the source or masked), "
            f"more than nodata.max_fraction {nodata.max_fraction:g}",
            "move the AOI inside the source's valid area or raise nodata.max_fraction",
        )
    dsm = dsm_valid = None
    if dsm_path is not None:
        dsm, record["dsm"] = reproject_dsm(dsm_path, grid)
        dsm, dsm_valid = fill_dsm(dsm, dsm_path, record["dsm"])
    return CityImage(
        city_id=city_id,
        rgb=rgb,
        georef=grid.georeference(),
        valid=None if valid.all() else valid,
        source=paths[0],
        dsm=dsm,
        target=record,
        dsm_valid=dsm_valid,
    )
