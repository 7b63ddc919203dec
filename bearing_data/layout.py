"""Where things live inside a bearing-data dataset root (all paths POSIX, relative to the root).

::

    manifest.json                       recipe, conventions, counts, every file's size + sha256
    croissant.json                      Croissant metadata (bearing-data croissant), not listed
    metadata.csv                        one row per sample (schemas/metadata.schema.json)
    tiles.csv  blocks.csv               tile and block tables
    cities/{city}/city.json             city record: georeference, grid, source (city.schema.json)
    cities/{city}/rsi.tif               the city image as ingested (cropped, nodata mask kept)
    cities/{city}/rsi.json              the reference-layout sidecar of rsi.tif
    cities/{city}/dsm.tif               DSM on the same grid, when the city has one
    cities/{city}/query.tif             the second epoch (recipe key query:) on the same grid
    cities/{city}/query_change.tif      where a synthetic epoch's ground changed (1 = changed)
    cities/{city}/query_dsm.tif         a synthetic epoch's own surface heights (same grid)
    tiles/{city}/{city}_rRR_cCC.jpg     remote-sensing tiles (RSTs)
    sat/{city}/{block}/{sample}.jpg     satellite-view patch of a pose, with {sample}.json beside
    poses/report.csv                    sample --poses: every given pose, sampled or why not
    query/{city}/{block}/{sample}.jpg   the same pose's patch of the query image (query_path)
    misregistration.csv                 image-vs-query shift per block (written by score)
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "BLOCKS_TABLE",
    "CITIES_DIR",
    "CITY_JSON",
    "CROISSANT",
    "EXCLUDED",
    "LEAKAGE_JSON",
    "MANIFEST",
    "METADATA",
    "MISREGISTRATION",
    "POSES_DIR",
    "POSE_REPORT",
    "QUERY_DIR",
    "SPLITS",
    "SPLITS_DIR",
    "SPLIT_COLUMN",
    "TILES_TABLE",
    "WEATHER_DIR",
    "city_dir",
    "city_dsm",
    "city_image",
    "city_query",
    "city_query_change",
    "city_query_dsm",
    "city_record",
    "city_sidecar",
    "portable_path",
    "sample_dir",
    "split_table",
    "tile_path",
]

MANIFEST = "manifest.json"
#: Croissant metadata of the dataset: it hashes the manifest, so the manifest never lists it.
CROISSANT = "croissant.json"
METADATA = "metadata.csv"
TILES_TABLE = "tiles.csv"
BLOCKS_TABLE = "blocks.csv"
CITIES_DIR = "cities"
CITY_JSON = "city.json"

#: The three splits, in order, and the value of a sample kept out of all of them.
SPLITS: tuple[str, str, str] = ("train", "val", "test")
EXCLUDED = "excluded"
#: The ``metadata.csv`` column holding a sample's split.
SPLIT_COLUMN = "split"
#: Folder of ``split`` outputs: ``{split}.csv`` per split and the leakage report.
SPLITS_DIR = "splits"
LEAKAGE_JSON = f"{SPLITS_DIR}/leakage.json"
#: Folder of ``augment`` outputs (weather images).
WEATHER_DIR = "weather"
#: Folder of ``sample --poses`` outputs: the report of every given pose.
POSES_DIR = "poses"
POSE_REPORT = f"{POSES_DIR}/report.csv"
#: Folder of the query patches (the second epoch of a city with ``query:``).
QUERY_DIR = "query"
#: The per-block misregistration table between a city's image and its query (``score``).
MISREGISTRATION = "misregistration.csv"


def city_dir(city_id: str) -> str:
    return f"cities/{city_id}"


def city_record(city_id: str) -> str:
    return f"{CITIES_DIR}/{city_id}/{CITY_JSON}"


def city_image(city_id: str) -> str:
    return f"cities/{city_id}/rsi.tif"


def city_query(city_id: str) -> str:
    return f"cities/{city_id}/query.tif"


def city_query_change(city_id: str) -> str:
    """Where a synthetic query epoch's ground changed (uint8 GeoTIFF, 1 = changed)."""
    return f"cities/{city_id}/query_change.tif"


def city_query_dsm(city_id: str) -> str:
    """A synthetic query epoch's own DSM (float32 GeoTIFF, metres: its buildings)."""
    return f"cities/{city_id}/query_dsm.tif"


def city_sidecar(city_id: str) -> str:
    return f"cities/{city_id}/rsi.json"


def city_dsm(city_id: str) -> str:
    return f"cities/{city_id}/dsm.tif"


def split_table(split: str) -> str:
    return f"{SPLITS_DIR}/{split}.csv"


def tile_path(city_id: str, tile_id: str, ext: str) -> str:
    return f"tiles/{city_id}/{tile_id}.{ext}"


def sample_dir(view: str, city_id: str, block_id: str) -> str:
    return f"{view}/{city_id}/{block_id}"


def portable_path(path: Path | str, base: Path | str) -> str:
    """``path`` relative to ``base`` (with ``..`` when outside it), POSIX: how a dataset names a
    file outside it, never by an absolute path of the building machine."""
    try:
        return Path(os.path.relpath(os.path.abspath(path), os.path.abspath(base))).as_posix()
    except ValueError:  # on another drive (Windows): the file name is all that is portable
        return Path(path).name
