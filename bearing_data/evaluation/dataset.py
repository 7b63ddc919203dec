"""A built dataset as the evaluator sees it: metadata, splits, georeferences, grids, tiles.

Everything is read lazily and cached: the metadata table once, each city's record and
georeference once, each block's four tiles (BGR) on first use, the city image only when a plot
or the navigation loop needs it.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.dataset import city_ids, load_dataset_city, read_city_record, select_split
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import BlockIndex, GridSpec
from bearing_data.io.codecs import read_image
from bearing_data.io.manifest import read_manifest
from bearing_data.io.tables import read_table
from bearing_data.sources.city import CityImage
from bearing_data.sources.georef import Georeference

from .localizer import BlockContext, Pose, Tiles

__all__ = ["VIEWS", "CityInfo", "EvalDataset", "query_column", "select_view"]

#: Query views ``--view`` accepts: the satellite-view patch, the rendered UAV view (UVP), or
#: the patch of the city's second epoch (recipe key ``query:``).
VIEWS = ("sat", "uav", "query")
#: The metadata column holding each view's query image.
_VIEW_COLUMNS = {"sat": "target_path", "uav": "uav_path", "query": "query_path"}
#: What a view's missing image is called, and the fix, for the error of a dataset without it.
_MISSING = {
    "uav": ("a UAV view", "render them with 'bearing-data render DATASET --view uav', or build "
            "with a recipe 'uav:' section"),
    "query": ("a query-epoch patch", "give the city a second image with the recipe key "
              "'query: {image: PATH}' and rebuild"),
}  # fmt: skip


def query_column(view: str) -> str:
    """The metadata column of a view's query image (``target_path``, ``uav_path`` or
    ``query_path``)."""
    if view not in VIEWS:
        raise ParameterError(f"--view '{view}' is not a view", f"use one of {', '.join(VIEWS)}")
    return _VIEW_COLUMNS[view]


def select_view(rows: pd.DataFrame, view: str, split: str = "") -> tuple[pd.DataFrame, int]:
    """Rows that have a query image in the view, and how many were skipped.

    Every sample has a satellite view; with ``uav`` (``query``) only those with a
    ``uav_path`` (``query_path``) are kept, and having none is an error.
    """
    col = query_column(view)
    if view == "sat":
        return rows, 0
    has = (
        rows[col].fillna("").astype(str).str.len() > 0
        if col in rows.columns
        else pd.Series(False, index=rows.index)
    )
    if not has.any():
        where = f" of split '{split}'" if split else ""
        what, fix = _MISSING[view]
        raise DatasetError(f"none of the {len(rows)} samples{where} has {what} (empty {col})", fix)
    return rows[has], int((~has).sum())


@dataclass(frozen=True)
class CityInfo:
    """One city's record, georeference and grid."""

    city_id: str
    record: dict[str, Any]
    georef: Georeference
    grid: GridSpec

    @property
    def norm_unit(self) -> float:
        return float(self.record["grid"].get("norm_unit_px", self.grid.norm_unit))

    @property
    def gsd_m(self) -> float:
        return float(self.record.get("gsd_m", self.georef.gsd))

    def block_centers(
        self, block_x: NDArray[np.int64], block_y: NDArray[np.int64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Block centre pixels for arrays of block indices (vectorised)."""
        t, s = self.grid.tile_size, self.grid.stride_tiles
        bx = np.asarray(block_x, dtype=np.float64)
        by = np.asarray(block_y, dtype=np.float64)
        return t * (bx * s + 1.0), t * (by * s + 1.0)


class EvalDataset:
    """Read-only access to a built dataset for evaluation and navigation."""

    TILE_CACHE_BLOCKS = 64

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        if (
            not (self.root / layout.METADATA).is_file()
            and not (self.root / layout.CITIES_DIR).is_dir()
        ):
            raise DatasetError(
                f"'{self.root}' is not a bearing-data dataset (no metadata.csv, no cities/)",
                "build one with 'bearing-data build RECIPE --out DATASET'",
            )
        self._cities: dict[str, CityInfo] = {}
        self._images: dict[str, CityImage] = {}
        self._tiles: OrderedDict[tuple[str, int, int], Tiles] = OrderedDict()

    # ------------------------------------------------------------------ tables
    @cached_property
    def metadata(self) -> pd.DataFrame:
        """``metadata.csv`` (ids and paths as text)."""
        return read_table(self.root / layout.METADATA)

    @cached_property
    def tile_paths(self) -> dict[str, str]:
        """Tile id -> dataset-relative path, from ``tiles.csv``."""
        tiles = read_table(self.root / layout.TILES_TABLE)
        return dict(zip(tiles["tile_id"].astype(str), tiles["path"].astype(str), strict=True))

    @cached_property
    def region_cell(self) -> int | None:
        """The cell size (blocks) of the dataset's region split, None for any other split:
        the spatial cluster of the confidence intervals (:mod:`.bootstrap`)."""
        section = read_manifest(self.root).get("split")
        if isinstance(section, dict) and section.get("strategy") == "region":
            cell = section.get("cell")
            return int(cell) if isinstance(cell, int) and cell > 0 else None
        return None

    @property
    def city_ids(self) -> list[str]:
        """Cities that have a record under ``cities/``."""
        return city_ids(self.root)

    def split(self, split: str) -> pd.DataFrame:
        """Metadata rows of a split (see :func:`bearing_data.dataset.select_split`)."""
        return select_split(self.metadata, split)

    def queries(self, split: str, view: str = "sat") -> tuple[pd.DataFrame, int]:
        """Rows of a split that have a query image in the view, and the count skipped
        (see :func:`select_view`)."""
        return select_view(self.split(split), view, split)

    # ------------------------------------------------------------------ cities
    def city(self, city_id: str) -> CityInfo:
        """A city's record, georeference and grid (cached)."""
        info = self._cities.get(city_id)
        if info is None:
            record = read_city_record(self.root, city_id)
            g = record["grid"]
            grid = GridSpec(
                int(record["width"]),
                int(record["height"]),
                int(g["tile_size"]),
                int(g["stride_tiles"]),
                float(g["sampling_half"]),
            )
            info = CityInfo(city_id, record, Georeference.from_record(record["georeference"]), grid)
            self._cities[city_id] = info
        return info

    def city_image(self, city_id: str) -> CityImage:
        """The city image as ingested (cached; large)."""
        img = self._images.get(city_id)
        if img is None:
            img, _ = load_dataset_city(self.root, city_id)
            self._images[city_id] = img
        return img

    def require_query(self) -> None:
        """A DatasetError naming the fix unless some city has a query image (``--view query``
        before anything runs)."""
        if not any(self.city(c).record.get("query") for c in self.city_ids):
            fix = _MISSING["query"][1]
            raise DatasetError(
                f"no city of '{self.root}' has a query image (recipe key query:)", fix
            )

    def query_image(self, city_id: str) -> NDArray[np.uint8]:
        """The city's second epoch (``cities/{city}/query.tif``) as BGR, on the city's grid;
        a DatasetError naming the fix when the city has none."""
        query = self.city_image(city_id).query
        if query is None:
            fix = _MISSING["query"][1]
            raise DatasetError(f"city '{city_id}' has no query image (recipe key query:)", fix)
        return query.bgr

    def patch_size(self, city_id: str | None = None) -> int:
        """The dataset's patch size in pixels (from metadata, else the tile size)."""
        meta = self.metadata if (self.root / layout.METADATA).is_file() else None
        if meta is not None and len(meta) and "patch_size" in meta.columns:
            rows = meta if city_id is None else meta[meta["city_id"].astype(str) == city_id]
            if len(rows):
                return int(rows["patch_size"].iloc[0])
        return self.city(city_id or self.city_ids[0]).grid.tile_size

    # ------------------------------------------------------------------ blocks
    def block_tiles(self, city_id: str, block: BlockIndex) -> Tiles:
        """The block's four tiles p1..p4 as BGR arrays (LRU-cached per block)."""
        key = (city_id, block.block_x, block.block_y)
        hit = self._tiles.get(key)
        if hit is not None:
            self._tiles.move_to_end(key)
            return hit
        info = self.city(city_id)
        paths = []
        for t in info.grid.block_tiles(block):
            tid = t.name(city_id)
            rel = self.tile_paths.get(tid)
            if rel is None:
                raise DatasetError(f"tiles.csv has no tile '{tid}'", "re-run 'bearing-data tile'")
            paths.append(self.root / rel)
        tiles: Tiles = (
            read_image(paths[0]),
            read_image(paths[1]),
            read_image(paths[2]),
            read_image(paths[3]),
        )
        self._tiles[key] = tiles
        while len(self._tiles) > self.TILE_CACHE_BLOCKS:
            self._tiles.popitem(last=False)
        return tiles

    def block_context(
        self,
        city_id: str,
        block: BlockIndex,
        *,
        with_tiles: bool = True,
        truth: Pose | None = None,
    ) -> BlockContext:
        """The :class:`BlockContext` of a block, with its tiles when asked."""
        info = self.city(city_id)
        tiles = self.block_tiles(city_id, block) if with_tiles else None
        return BlockContext(
            city_id=city_id,
            block=block,
            center=info.grid.block_center(block),
            norm_unit=info.norm_unit,
            tile_size=info.grid.tile_size,
            gsd_m=info.gsd_m,
            tiles=tiles,
            truth=truth,
        )
