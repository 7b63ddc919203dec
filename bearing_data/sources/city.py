"""City image (RSI) ingestion and writing: GeoTIFF in any CRS, or JPEG/PNG + reference sidecar.

A loaded :class:`CityImage` holds the RGB pixels, a validity mask (nodata), the georeference and,
when there is one, a DSM on the same grid. Sizes that are not a multiple of the tile size are
cropped (centred) or refused, as the recipe's :class:`FitPolicy` says; nothing is resampled.
A mirrored geotransform (row 0 at the south edge, or column 0 at the east edge) is flipped to
north-up on read, pixels, mask and DSM alike, so tiles and heading labels are never mirrored;
pixels that are not square on the ground are refused (see :func:`check_square_pixels`).
"""

from __future__ import annotations

import json
import warnings
from contextvars import ContextVar
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import rasterio
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError
from pyproj import CRS
from rasterio.enums import MaskFlags
from rasterio.errors import NotGeoreferencedWarning, RasterioError
from rasterio.windows import Window as RioWindow

from bearing_data.errors import GeoreferenceError, ImageReadError, OutputPathError, ParameterError
from bearing_data.io.codecs import atomic_path
from bearing_data.sources.georef import Georeference, north_up_flips
from bearing_data.sources.reference import (
    georeference_from_name,
    georeference_from_sidecar,
    parse_reference_name,
)

__all__ = [
    "GDAL_THREADS",
    "CityImage",
    "FitPolicy",
    "NodataPolicy",
    "QueryImage",
    "check_square_pixels",
    "control_points",
    "fit_window",
    "geotiff_georeference",
    "load_city",
    "load_dsm",
    "write_geotiff",
]


#: ``GDAL_NUM_THREADS`` of the reads and warps of a city (here and in :mod:`.warp`): every core,
#: unless the caller runs on one worker of many (``build.units``: the workers are the parallelism).
GDAL_THREADS: ContextVar[str] = ContextVar("GDAL_THREADS", default="ALL_CPUS")

RASTER_SUFFIXES = (".tif", ".tiff")
#: Tile size (px) of the GeoTIFFs the toolkit writes.
GEOTIFF_BLOCK = 256
#: Largest relative difference between a pixel's ground width and height taken as square: above
#: the 0.4 % of the reference's 111,000 m per degree grid, far below a real 0.25 x 0.3 m pixel.
SQUARE_TOLERANCE = 0.01
PLAIN_SUFFIXES = (".jpg", ".jpeg", ".png")
Image.MAX_IMAGE_PIXELS = 1 << 31  # city images are large on purpose


@dataclass(frozen=True)
class FitPolicy:
    """What to do with an image whose size is not a multiple of the tile size, or not square."""

    fit: Literal["error", "crop"] = "error"
    shape: Literal["any", "square"] = "any"


@dataclass(frozen=True)
class NodataPolicy:
    """How nodata is found and how much of it a pose footprint may touch."""

    black_border: bool = False
    black_threshold: int = 8
    max_fraction: float = 0.0
    max_tries: int = 50


@dataclass(frozen=True, eq=False)
class QueryImage:
    """A second epoch of a city's ground (another date, season or sensor) on the city's own
    grid: same shape, transform and CRS. Where it came from (a file warped onto the grid, a
    synthetic epoch) is only in ``record``; tiling and sampling take any such array."""

    rgb: NDArray[np.uint8]
    valid: NDArray[np.bool_] | None
    #: What city.json records of it (``kind`` and the kind's own keys: files, bands, ...).
    record: dict[str, Any]
    #: Where the ground itself changed between the epochs (a synthetic epoch knows; a file
    #: query does not: None).
    change_mask: NDArray[np.bool_] | None = None
    #: The epoch's own surface heights (m) when it has them (a synthetic epoch: its buildings
    #: added and removed); None: the city's DSM stands for it (a file query).
    dsm: NDArray[np.float32] | None = None

    @cached_property
    def bgr(self) -> NDArray[np.uint8]:
        """The pixels in OpenCV's channel order (the query patches are cut from them)."""
        return _to_bgr(self.rgb)

    @property
    def nodata_fraction(self) -> float:
        return _nodata_share(self.valid)


@dataclass(frozen=True, eq=False)
class CityImage:
    """One city: pixels, validity mask (None when every pixel is valid), georeference, DSM."""

    city_id: str
    rgb: NDArray[np.uint8]
    georef: Georeference
    valid: NDArray[np.bool_] | None
    source: Path
    dsm: NDArray[np.float32] | None = None
    alt: float = 0.0
    time: str = ""
    crop_offset: tuple[int, int] = (0, 0)
    target: dict[str, Any] | None = None  # how it was put onto a metric grid (sources.warp)
    dsm_valid: NDArray[np.bool_] | None = None  # where a reprojected DSM had heights
    query: QueryImage | None = None  # the second epoch on this grid (recipe key query:)

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @cached_property
    def bgr(self) -> NDArray[np.uint8]:
        """The pixels in OpenCV's channel order, made once for the many patches cut from them."""
        return _to_bgr(self.rgb)

    @property
    def nodata_fraction(self) -> float:
        return _nodata_share(self.valid)


def _to_bgr(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), dtype=np.uint8)


def _nodata_share(valid: NDArray[np.bool_] | None) -> float:
    return 0.0 if valid is None else float(1.0 - valid.mean())


def _rasterio_reason(exc: RasterioError) -> str:
    """First line of a rasterio error; GDAL's own message when rasterio only points to it."""
    cause = exc.__cause__
    text = str(cause) if cause is not None and "previous exception" in str(exc) else str(exc)
    return (text.strip().splitlines() or [type(exc).__name__])[0]


def _crs_of(ds: Any) -> CRS | None:
    """A rasterio dataset's CRS as a pyproj CRS (None when it has none)."""
    return CRS.from_wkt(ds.crs.to_wkt()) if ds.crs else None


def control_points(ds: Any) -> str | None:
    """'N GCPs' or 'RPCs' when a dataset without a CRS is georeferenced by ground control
    points or rational polynomial coefficients (warped by :mod:`sources.warp`), else None."""
    if ds.crs:
        return None
    if ds.gcps[0]:
        return f"{len(ds.gcps[0])} GCPs"
    return "RPCs" if ds.rpcs else None


def refuse_control_points(path: Path, kind: str) -> GeoreferenceError:
    """The one-line refusal of a GCP/RPC source that is not put onto a target grid."""
    return GeoreferenceError(
        f"image '{path}' is georeferenced by {kind}, not a geotransform",
        f"set gsd: (or crs:) in the recipe so it is warped through its {kind.split()[-1]}",
    )


def geotiff_georeference(path: Path) -> Georeference:
    """The georeference of a GeoTIFF that has a CRS, read from its header: no pixels decoded
    (workers reopening a city whose pixels they already have)."""
    try:
        with rasterio.open(path) as ds:
            crs = _crs_of(ds)
            if crs is None:
                raise GeoreferenceError(f"GeoTIFF '{path}' has no CRS", "rebuild the dataset")
            return Georeference(crs, ds.transform, ds.width, ds.height)
    except RasterioError as exc:
        raise ImageReadError(path, _rasterio_reason(exc)) from exc


def _read_geotiff(path: Path) -> tuple[NDArray[np.uint8], NDArray[np.bool_] | None, Any, Any]:
    """Pixels, validity mask, pyproj CRS (or None) and affine transform of a GeoTIFF."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            # GDAL decompresses the GeoTIFF's blocks on every core (about half the time on 2)
            with rasterio.Env(GDAL_NUM_THREADS=GDAL_THREADS.get()), rasterio.open(path) as ds:
                tied = control_points(ds)
                if tied is not None:
                    raise refuse_control_points(path, tied)
                if ds.count not in (1, 3, 4):
                    raise ImageReadError(
                        path,
                        f"{ds.count} bands; expected 1 (grey), 3 or 4 (RGB[A])",
                        "pick the bands in the recipe (bands: [r, g, b])",
                    )
                if ds.dtypes[0] != "uint8":
                    raise ImageReadError(
                        path,
                        f"pixel type {ds.dtypes[0]}; read natively, only 8-bit imagery works",
                        "give the city a scale: in the recipe (e.g. scale: {method: percentile}), "
                        "or a gsd (tile --gsd), to map it to 8 bits",
                    )
                if ds.count >= 3:  # straight into (H, W, 3): no band-first copy to reorder
                    rgb = np.empty((ds.height, ds.width, 3), np.uint8)
                    ds.read([1, 2, 3], out=np.moveaxis(rgb, -1, 0))
                else:
                    rgb = np.repeat(ds.read(1)[:, :, None], 3, axis=2)
                # no nodata value, mask band or alpha: every pixel is valid, nothing to read
                all_valid = all(f == [MaskFlags.all_valid] for f in ds.mask_flag_enums)
                mask = None if all_valid else ds.dataset_mask() > 0
                crs = _crs_of(ds)
                transform = ds.transform if ds.crs else None
    except RasterioError as exc:
        raise ImageReadError(path, _rasterio_reason(exc)) from exc
    return rgb, (None if mask is None or mask.all() else mask), crs, transform


def _flip(arr: NDArray[Any], rows: bool, cols: bool) -> NDArray[Any]:
    """``arr`` (rows first) with its rows and/or columns reversed."""
    if rows:
        arr = arr[::-1]
    if cols:
        arr = arr[:, ::-1]
    return np.ascontiguousarray(arr) if rows or cols else arr


def check_square_pixels(georef: Georeference, path: Path) -> None:
    """Refuse pixels whose ground width and height differ (labels assume square pixels)."""
    mx, my = georef.meters_per_pixel()
    if abs(mx - my) <= SQUARE_TOLERANCE * max(mx, my):
        return
    if georef.is_geographic:
        sizes = f"{mx:.4g} m (x) by {my:.4g} m (y) on the ground"
        fix = f"gdalwarp -t_srs EPSG:<UTM zone> -tr {min(mx, my):.4g} {min(mx, my):.4g}"
    else:
        a, b, _, d, e, _ = tuple(georef.transform)[:6]
        sx, sy = float(np.hypot(a, d)), float(np.hypot(b, e))
        unit = georef.crs.axis_info[0].unit_name if georef.crs.axis_info else "CRS units"
        unit = "m" if unit == "metre" else unit
        sizes = f"{sx:.6g} {unit} (x) by {sy:.6g} {unit} (y)"
        fix = f"gdalwarp -tr {min(sx, sy):.6g} {min(sx, sy):.6g}"
    raise GeoreferenceError(
        f"image '{path}' has non-square pixels: {sizes}",
        f"resample to square pixels, e.g. {fix}, or set gsd: in the recipe",
    )


def _read_plain(path: Path) -> NDArray[np.uint8]:
    """RGB pixels of a JPEG/PNG, refusing truncated or corrupt files."""
    try:
        with Image.open(path) as im:
            im.load()
            rgb = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise ImageReadError(path, str(exc) or type(exc).__name__) from exc
    return np.ascontiguousarray(rgb)


def _plain_georeference(path: Path, width: int, height: int) -> tuple[Georeference, dict[str, Any]]:
    """Georeference of a non-GeoTIFF image from its sidecar JSON, else from its file name."""
    sidecar_path = path.with_suffix(".json")
    if sidecar_path.exists():
        try:
            sidecar = json.loads(sidecar_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise GeoreferenceError(
                f"sidecar '{sidecar_path}' is not valid JSON ({exc})", "fix or remove the sidecar"
            ) from exc
        if not isinstance(sidecar, dict):
            raise GeoreferenceError(f"sidecar '{sidecar_path}' is not a JSON object")
        return georeference_from_sidecar(sidecar, sidecar_path, width, height), sidecar
    name = parse_reference_name(path)
    if name is None:
        raise GeoreferenceError(
            f"image '{path}' has no georeference: no sidecar '{sidecar_path.name}' and the name "
            "does not follow '{lat}_{lng}_{alt}_{height_m}_{width_m}_4326_city'",
            "use a GeoTIFF with a CRS, add the sidecar JSON, or rename the file",
        )
    return georeference_from_name(name, width, height), {"alt": name.alt}


def fit_window(
    width: int, height: int, tile_size: int, policy: FitPolicy, path: Path
) -> tuple[int, int, int, int]:
    """(col_off, row_off, width, height) of the part of the image to keep (from its size
    alone, so a pre-flight estimate knows a city's grid without reading its pixels)."""
    if width < 2 * tile_size or height < 2 * tile_size:
        raise ParameterError(
            f"image '{path}' is {width}x{height} px, smaller than one block "
            f"({2 * tile_size}x{2 * tile_size} px at tile size {tile_size})",
            "use a larger image or a smaller tile_size",
        )
    new_w, new_h = width, height
    if policy.shape == "square" and width != height:
        if policy.fit == "error":
            raise ParameterError(
                f"image '{path}' is {width}x{height} px, not square",
                "crop it, or set fit: crop (or shape: any) in the recipe",
            )
        new_w = new_h = min(width, height)
    if new_w % tile_size or new_h % tile_size:
        if policy.fit == "error":
            raise ParameterError(
                f"image '{path}' is {width}x{height} px, not a multiple of the tile size "
                f"{tile_size}",
                "set fit: crop in the recipe to crop it centred, or choose a tile_size that "
                "divides the image",
            )
        new_w -= new_w % tile_size
        new_h -= new_h % tile_size
    return (width - new_w) // 2, (height - new_h) // 2, new_w, new_h


def _black_border_mask(rgb: NDArray[np.uint8], threshold: int) -> NDArray[np.bool_] | None:
    """Invalid pixels: near-black regions connected to the image border (JPEG map edges)."""
    dark = (rgb.max(axis=2) <= threshold).astype(np.uint8)
    if not dark.any():
        return None
    _, labels = cv2.connectedComponents(dark, connectivity=4)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    border = border[border > 0]
    if border.size == 0:
        return None
    return ~np.isin(labels, border)


def load_dsm(
    path: Path, georef: Georeference, flips: tuple[bool, bool] = (False, False)
) -> NDArray[np.float32]:
    """A single-band DSM GeoTIFF on the same grid as the city image (heights in metres), made
    north-up like the image: by its own geotransform, or by ``flips`` (the image's) when it has
    no CRS."""
    try:
        with rasterio.open(path) as ds:
            if (ds.width, ds.height) != (georef.width, georef.height):
                raise GeoreferenceError(
                    f"DSM '{path}' is {ds.width}x{ds.height} px but the city is "
                    f"{georef.width}x{georef.height} px",
                    "give a DSM on the same grid as the city image",
                )
            dsm: NDArray[np.float32] = ds.read(1).astype(np.float32)
            own = north_up_flips(ds.transform) if ds.crs else flips
    except RasterioError as exc:
        raise ImageReadError(path, _rasterio_reason(exc)) from exc
    return _flip(dsm, *own)


def load_city(
    path: Path | str,
    city_id: str,
    *,
    tile_size: int = 256,
    fit: FitPolicy | None = None,
    nodata: NodataPolicy | None = None,
    dsm_path: Path | str | None = None,
) -> CityImage:
    """Read a city image and its georeference, then apply the fit and nodata policies."""
    path = Path(path)
    fit = fit or FitPolicy()
    nodata = nodata or NodataPolicy()
    if not path.is_file():
        raise ImageReadError(path, "no such file", "check the path in the recipe or command")
    suffix = path.suffix.lower()
    extra: dict[str, Any] = {}
    flips = (False, False)
    if suffix in RASTER_SUFFIXES:
        rgb, valid, crs, transform = _read_geotiff(path)
        h, w = rgb.shape[:2]
        if crs is not None:
            flips = north_up_flips(transform)
            georef = Georeference(crs, transform, w, h).flipped(*flips)
            rgb = _flip(rgb, *flips)
            valid = None if valid is None else _flip(valid, *flips)
        else:
            try:
                georef, extra = _plain_georeference(path, w, h)
            except GeoreferenceError as exc:
                raise GeoreferenceError(
                    f"GeoTIFF '{path}' has no CRS and no usable sidecar or reference name "
                    f"({exc.problem})",
                    "assign a CRS (gdal_edit.py -a_srs) or add the sidecar JSON",
                ) from exc
    elif suffix in PLAIN_SUFFIXES:
        rgb = _read_plain(path)
        h, w = rgb.shape[:2]
        georef, extra = _plain_georeference(path, w, h)
        valid = None
    else:
        raise ImageReadError(
            path, f"unsupported file type '{path.suffix}'", "use a GeoTIFF, JPEG or PNG"
        )

    check_square_pixels(georef, path)
    col, row, new_w, new_h = fit_window(w, h, tile_size, fit, path)
    if (new_w, new_h) != (w, h):
        rgb = np.ascontiguousarray(rgb[row : row + new_h, col : col + new_w])
        valid = None if valid is None else valid[row : row + new_h, col : col + new_w]
        georef = georef.cropped(col, row, new_w, new_h)
    if nodata.black_border:
        border = _black_border_mask(rgb, nodata.black_threshold)
        if border is not None:
            valid = border if valid is None else (valid & border)
    if valid is not None and valid.all():
        valid = None

    dsm = None
    if dsm_path is not None:
        full = load_dsm(Path(dsm_path), Georeference(georef.crs, georef.transform, w, h), flips)
        dsm = np.ascontiguousarray(full[row : row + new_h, col : col + new_w])
    alt = extra.get("alt", 0.0)
    return CityImage(
        city_id=city_id,
        rgb=rgb,
        georef=georef,
        valid=valid,
        source=path,
        dsm=dsm,
        alt=float(alt) if isinstance(alt, (int, float)) else 0.0,
        time=str(extra.get("time", "")),
        crop_offset=(col, row),
    )


def write_geotiff(
    path: Path,
    data: NDArray[Any],
    georef: Georeference,
    *,
    valid: NDArray[np.bool_] | None = None,
    nodata: float | None = None,
) -> None:
    """Write a (H, W, bands) or (H, W) array as a tiled, deflate-compressed GeoTIFF, atomically.

    The pixels go in one row of tiles at a time: rasterio copies each write to band-first
    order, and a tile row's copy is small and reused where the whole image's would be a
    fresh image-sized allocation. The file is the same, byte for byte."""
    arr = data if data.ndim == 3 else data[:, :, None]
    profile = {
        "driver": "GTiff",
        "width": georef.width,
        "height": georef.height,
        "count": arr.shape[2],
        "dtype": arr.dtype.name,
        "crs": georef.crs.to_wkt(),
        "transform": georef.transform,
        "tiled": True,
        "blockxsize": GEOTIFF_BLOCK,
        "blockysize": GEOTIFF_BLOCK,
        "compress": "deflate",
        "zlevel": 1,
        "predictor": 2 if arr.dtype.kind in "ui" else 3,
        "nodata": nodata,
    }
    try:
        with atomic_path(path) as tmp, rasterio.open(tmp, "w", **profile) as ds:
            for row in range(0, georef.height, GEOTIFF_BLOCK):
                rows = arr[row : row + GEOTIFF_BLOCK]
                window = RioWindow(0, row, georef.width, rows.shape[0])
                ds.write(np.moveaxis(rows, -1, 0), window=window)
            if valid is not None:
                ds.write_mask(valid.astype(np.uint8) * 255)
    except RasterioError as exc:
        raise OutputPathError(
            f"cannot write GeoTIFF '{path}' ({_rasterio_reason(exc)})",
            "choose a folder you can write to",
        ) from exc
