"""Many cities from one large source: its valid area tiled into square AOIs on the target grid.

The windows lie on a regular lattice in the target CRS (the UTM zone of the source centre by
default), as many as fit the source's extent, centred on it, one step apart (the city side, less
the overlap). The side is what the build makes of ``size_m`` at ``gsd``: whole tiles, at least a
block (:func:`~bearing_data.sources.grid.aoi_side_px`), so the recipe's cities are exactly the
windows judged here.

A window is kept when its nodata share is at most ``max_nodata``, estimated on a lattice of
cells of ``side / CELLS`` without reading the source at full resolution: each file's validity
mask is read decimated (served from its overviews when it has them) to pixels about one cell
wide, eroded by one pixel (an averaged overview reads a partly nodata pixel as valid), and a
cell is valid when its four corners fall inside a file on a valid pixel. For files whose
footprints are convex (every GeoTIFF, and mosaics of abutting files) a valid cell lies wholly in
valid area, so the estimate errs towards skipping a window, never towards a city the build
would refuse. Of the lattice that fits the extent and those a row or a column smaller (wider
margins), the one keeping the most windows is used. :func:`window_lattice` is pure;
:func:`file_masks` does the reads.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from affine import Affine
from numpy.typing import NDArray
from pyproj import CRS, Transformer
from rasterio.enums import Resampling
from rasterio.errors import RasterioError

from bearing_data.errors import GeoreferenceError, ImageReadError, ParameterError
from bearing_data.io.codecs import write_atomic
from bearing_data.io.staging import check_output_path
from bearing_data.layout import portable_path
from bearing_data.schemas import validator
from bearing_data.sources.georef import WGS84, normalize_lon
from bearing_data.sources.grid import Bounds, aoi_side_px, target_crs
from bearing_data.sources.warp import _georeference as file_georeference
from bearing_data.sources.warp import _reason as reason
from bearing_data.sources.warp import open_raster, source_extent

__all__ = [
    "CELLS",
    "CityPlan",
    "CityWindow",
    "FileMask",
    "Tiling",
    "cities_recipe",
    "city_id",
    "file_masks",
    "plan_cities",
    "valid_cells",
    "window_lattice",
    "window_shares",
    "write_cities_recipe",
]

#: Cells per window side in the validity lattice (the share's resolution).
CELLS = 64


@dataclass(frozen=True)
class Tiling:
    """The window lattice in the target CRS: the first window's north-west corner, the window
    side and step (metres), rows and columns (row 0 at the north)."""

    crs: CRS
    x0: float
    y0: float
    side_m: float
    step_m: float
    rows: int
    cols: int

    def centre(self, row: int, col: int) -> tuple[float, float]:
        """A window's centre in the target CRS."""
        half = self.side_m / 2
        return self.x0 + col * self.step_m + half, self.y0 - row * self.step_m - half

    @property
    def cell_m(self) -> float:
        """The side of a validity cell."""
        return self.side_m / CELLS

    @property
    def cell_shape(self) -> tuple[int, int]:
        """(rows, cols) of validity cells that cover every window."""
        span = [self.side_m + (n - 1) * self.step_m for n in (self.rows, self.cols)]
        return tuple(math.ceil(s / self.cell_m - 1e-6) for s in span)  # type: ignore[return-value]


@dataclass(frozen=True)
class CityWindow:
    """One kept window: its lattice position, centre in WGS84 and its estimated nodata share."""

    row: int
    col: int
    center_lonlat: tuple[float, float]
    nodata_fraction: float


@dataclass(frozen=True)
class CityPlan:
    """The lattice, the kept windows and the city side in pixels at the asked gsd."""

    tiling: Tiling
    windows: tuple[CityWindow, ...]
    side_px: int
    gsd: float


def window_lattice(
    bounds: Bounds, side_m: float, crs: CRS, overlap: float = 0.0, fewer: tuple[int, int] = (0, 0)
) -> Tiling:
    """The lattice of whole ``side_m`` windows, ``overlap`` (a share of the side) apart, that
    fits ``bounds`` (in ``crs``), centred in them; ``fewer`` rows and columns than fit."""
    if not 0.0 <= overlap < 1.0:
        raise ParameterError(
            f"--overlap {overlap:g} is not in [0, 1)",
            "give the share of a city side that neighbours share, e.g. 0.25",
        )
    step = side_m * (1.0 - overlap)
    xmin, ymin, xmax, ymax = bounds
    width, height = xmax - xmin, ymax - ymin
    if min(width, height) < side_m * (1 - 1e-9):
        raise GeoreferenceError(
            f"the source is {width:.0f} x {height:.0f} m, smaller than one city of {side_m:g} m",
            "give a smaller --size-m",
        )
    cols = max(1, math.floor((width - side_m) / step + 1e-9) + 1 - fewer[1])
    rows = max(1, math.floor((height - side_m) / step + 1e-9) + 1 - fewer[0])
    x0 = xmin + (width - side_m - (cols - 1) * step) / 2
    y0 = ymax - (height - side_m - (rows - 1) * step) / 2
    return Tiling(crs, x0, y0, side_m, step, rows, cols)


def _eroded(valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Valid where a pixel and its eight neighbours are (the raster's edge padded by itself)."""
    p = np.pad(valid, 1, mode="edge")
    h, w = valid.shape
    out = valid.copy()
    for dy in range(3):
        for dx in range(3):
            out &= p[dy : dy + h, dx : dx + w]
    return out


@dataclass(frozen=True)
class FileMask:
    """One file's validity, decimated and eroded (see the module doc), with its georeference."""

    crs: CRS
    transform: Affine
    width: int
    height: int
    good: NDArray[np.bool_]


def file_masks(paths: tuple[Path, ...], cell_m: float) -> list[FileMask]:
    """Each file's mask read decimated to pixels about ``cell_m`` wide, eroded by one pixel."""
    _, _, _, each = source_extent(paths)
    out = []
    for path, ext in zip(paths, each, strict=True):
        factor = max(1, math.floor(cell_m / ext.ground_gsd))
        h, w = max(1, math.ceil(ext.height / factor)), max(1, math.ceil(ext.width / factor))
        try:
            with open_raster(path) as ds:
                crs, tf = file_georeference(ds, path)
                mask = ds.dataset_mask(out_shape=(h, w), resampling=Resampling.average)
        except RasterioError as exc:
            raise ImageReadError(path, reason(exc)) from exc
        out.append(FileMask(crs, tf, ext.width, ext.height, _eroded(mask == 255)))
    return out


def valid_cells(masks: list[FileMask], tiling: Tiling) -> NDArray[np.bool_]:
    """(cell rows, cell cols): whether a cell lies wholly in valid area of the files (its four
    corners inside a file, on valid pixels of its eroded, decimated mask)."""
    ny, nx = tiling.cell_shape
    xs = tiling.x0 + tiling.cell_m * np.arange(nx + 1)
    ys = tiling.y0 - tiling.cell_m * np.arange(ny + 1)
    gx, gy = np.meshgrid(xs, ys)
    corner_ok = np.zeros(gx.shape, bool)
    for m in masks:
        fx, fy = gx, gy
        if m.crs != tiling.crs:
            fx, fy = Transformer.from_crs(tiling.crs, m.crs, always_xy=True).transform(gx, gy)
        col, row = ~m.transform @ (np.asarray(fx), np.asarray(fy))
        h, w = m.good.shape
        tol = 1e-6 * m.width / w  # a corner on the file's edge (windows aligned with it) is inside
        inside = (col >= -tol) & (col <= m.width + tol) & (row >= -tol) & (row <= m.height + tol)
        mc = np.clip((col / m.width * w).astype(int), 0, w - 1)
        mr = np.clip((row / m.height * h).astype(int), 0, h - 1)
        corner_ok |= inside & m.good[mr, mc]
    c = corner_ok
    return c[:-1, :-1] & c[:-1, 1:] & c[1:, :-1] & c[1:, 1:]


def window_shares(valid: NDArray[np.bool_], tiling: Tiling) -> NDArray[np.float64]:
    """(rows, cols): each window's nodata share, the area-weighted mean of its invalid cells."""
    step = tiling.step_m / tiling.cell_m  # a window's offset per lattice step, in cells

    def weights(n: int, cells: int) -> NDArray[np.float64]:
        edges = np.arange(cells + 1, dtype=float)
        start = step * np.arange(n)[:, None]
        cover = np.clip(edges[None, 1:], start, start + CELLS) - np.clip(
            edges[None, :-1], start, start + CELLS
        )
        return np.asarray(cover / CELLS, float)

    wy, wx = weights(tiling.rows, valid.shape[0]), weights(tiling.cols, valid.shape[1])
    return np.asarray(1.0 - wy @ valid.astype(float) @ wx.T, float)


def plan_cities(
    paths: tuple[Path, ...],
    size_m: float,
    gsd: float,
    *,
    tile_size: int = 256,
    crs: str = "utm",
    overlap: float = 0.0,
    max_nodata: float = 0.0,
) -> CityPlan:
    """The lattice over the sources' extent and the windows whose nodata share is at most
    ``max_nodata`` (row by row from the north-west)."""
    if not size_m > 0:
        raise ParameterError(f"--size-m {size_m:g} is not positive", "give --size-m in metres, > 0")
    if not gsd > 0:
        raise ParameterError(f"--gsd {gsd:g} is not positive", "give --gsd in metres, > 0")
    if not 0.0 <= max_nodata <= 1.0:
        raise ParameterError(f"--max-nodata {max_nodata:g} is not in [0, 1]",
                             "give a share between 0 and 1")  # fmt: skip
    extent, _, _, _ = source_extent(paths)
    ll = extent.bounds_in(WGS84)
    target = target_crs(crs, ((ll[0] + ll[2]) / 2, (ll[1] + ll[3]) / 2), extent.crs)
    if target.is_geographic:
        raise ParameterError(f"crs '{crs}' is geographic: windows of --size-m metres need metres",
                             "give --crs utm or a projected EPSG code")  # fmt: skip
    side_px = aoi_side_px(size_m, gsd, tile_size)
    bounds, side = extent.bounds_in(target), side_px * gsd
    masks = file_masks(paths, side / CELLS)
    # the lattice that fits, and the ones a row or column smaller (wider margins): a lattice
    # filling the bounds loses its edge windows to slivers of a rotated source's edge
    best: tuple[int, Tiling, NDArray[np.float64]] | None = None
    for fewer in ((0, 0), (1, 0), (0, 1), (1, 1)):
        tiling = window_lattice(bounds, side, target, overlap, fewer)
        shares = window_shares(valid_cells(masks, tiling), tiling)
        n = int((shares <= max_nodata + 1e-9).sum())
        if best is None or n > best[0]:
            best = (n, tiling, shares)
    assert best is not None
    _, tiling, shares = best
    to_ll = Transformer.from_crs(target, WGS84, always_xy=True)
    kept = []
    for row in range(tiling.rows):
        for col in range(tiling.cols):
            share = max(0.0, float(shares[row, col]))
            if share <= max_nodata + 1e-9:
                lon, lat = to_ll.transform(*tiling.centre(row, col))
                kept.append(CityWindow(row, col, (float(normalize_lon(lon)), lat), share))
    if not kept:
        raise GeoreferenceError(
            f"every one of the {tiling.rows * tiling.cols} windows of {side_px * gsd:g} m is more "
            f"than {max_nodata:.0%} nodata",
            "raise --max-nodata, give a smaller --size-m, or check the source's nodata",
        )
    return CityPlan(tiling, tuple(kept), side_px, gsd)


def city_id(index: int) -> str:
    """The id of the index-th city: 'c' and three base-36 digits (the schema's 2-4 chars)."""
    digits = "0123456789abcdefghijklmnopqrstuvwxyz"
    if index >= 36**3:
        raise ParameterError(f"{index + 1} cities are more than one recipe names ({36**3})",
                             "give a larger --size-m or split the source")  # fmt: skip
    return "c" + "".join(digits[index // 36**k % 36] for k in (2, 1, 0))


def cities_recipe(plan: CityPlan, image: str | list[str], *, name: str, tile_size: int = 256,
                  max_nodata: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """A build recipe (a mapping, schema-valid) with one city per kept window; ``image`` as
    the recipe writes it (relative to the recipe)."""
    t = plan.tiling
    code = t.crs.to_epsg()
    crs_key = f"EPSG:{code}" if code is not None else "source"  # only 'source' lacks a code
    side = t.side_m
    cities = [
        {"id": city_id(i), "name": f"r{w.row}c{w.col}", "image": image, "gsd": plan.gsd,
         "crs": crs_key, "aoi": {"center": [round(w.center_lonlat[0], 9),
                                            round(w.center_lonlat[1], 9)], "size_m": side}}
        for i, w in enumerate(plan.windows)
    ]  # fmt: skip
    recipe: dict[str, Any] = {
        "name": name,
        "description": f"{len(cities)} of {t.rows} x {t.cols} windows of {side:g} m "
        f"({plan.side_px} px at {plan.gsd:g} m per pixel) in {crs_key}, {t.step_m:g} m apart "
        "(bearing-data cities)",
        "cities": cities,
    }
    if tile_size != 256:
        recipe["grid"] = {"tile_size": tile_size}
    if max_nodata > 0:
        recipe["nodata"] = {"max_fraction": max_nodata}
    validator("recipe").validate(recipe)
    return recipe


def write_cities_recipe(
    sources: list[Path],
    out: Path,
    *,
    size_m: float,
    gsd: float,
    tile_size: int = 256,
    crs: str = "utm",
    overlap: float = 0.0,
    max_nodata: float = 0.0,
    name: str | None = None,
) -> tuple[dict[str, Any], CityPlan]:
    """Plan the cities (:func:`plan_cities`) and write their recipe to ``out`` (YAML, image
    paths relative to its folder); nothing is written when a check fails."""
    check_output_path(out, "--out")
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise ParameterError(f"--out '{out}' is not a .yaml file", "give --out recipe.yaml")
    if tile_size < 128:  # a block of two tiles must hold the recipe's default 256 px patch
        raise ParameterError(
            f"--tile-size {tile_size} is below 128",
            "give --tile-size >= 128 (a block holds the 256 px patch)",
        )
    paths = tuple(Path(p) for p in sources)
    plan = plan_cities(paths, size_m, gsd, tile_size=tile_size, crs=crs, overlap=overlap,
                       max_nodata=max_nodata)  # fmt: skip
    stem = out.stem if out.stem[:1].isalnum() else f"r{out.stem}"
    title = name or "".join(ch if ch.isalnum() or ch in "._-" else "-" for ch in stem)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", title):
        raise ParameterError(
            f"--name '{title}' is not a dataset name",
            "use letters, digits, '.', '_' and '-', starting with a letter or digit",
        )
    written = [portable_path(p, out.parent) for p in paths]
    recipe = cities_recipe(plan, written[0] if len(written) == 1 else written, name=title,
                           tile_size=tile_size, max_nodata=max_nodata)  # fmt: skip
    text = yaml.safe_dump(recipe, sort_keys=False, default_flow_style=None, width=100)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, text.encode("utf-8"))
    return recipe, plan
