"""Where things live inside a bearing-data dataset root (all paths POSIX, relative to the root).

::

    manifest.json                       recipe, conventions, counts, every file's size + sha256
    metadata.csv                        one row per sample (schemas/metadata.schema.json)
    tiles.csv  blocks.csv               tile and block tables
    cities/{city}/city.json             city record: georeference, grid, source (city.schema.json)
    cities/{city}/rsi.tif               the city image as ingested (cropped, nodata mask kept)
    cities/{city}/rsi.json              the reference-layout sidecar of rsi.tif
    cities/{city}/dsm.tif               DSM on the same grid, when the city has one
    tiles/{city}/{city}_rRR_cCC.jpg     remote-sensing tiles (RSTs)
    sat/{city}/{block}/{sample}.jpg     satellite-view patch of a pose, with {sample}.json beside
"""

from __future__ import annotations

__all__ = [
    "BLOCKS_TABLE",
    "MANIFEST",
    "METADATA",
    "TILES_TABLE",
    "city_dir",
    "city_dsm",
    "city_image",
    "city_record",
    "city_sidecar",
    "sample_dir",
    "tile_path",
]

MANIFEST = "manifest.json"
METADATA = "metadata.csv"
TILES_TABLE = "tiles.csv"
BLOCKS_TABLE = "blocks.csv"


def city_dir(city_id: str) -> str:
    return f"cities/{city_id}"


def city_record(city_id: str) -> str:
    return f"cities/{city_id}/city.json"


def city_image(city_id: str) -> str:
    return f"cities/{city_id}/rsi.tif"


def city_sidecar(city_id: str) -> str:
    return f"cities/{city_id}/rsi.json"


def city_dsm(city_id: str) -> str:
    return f"cities/{city_id}/dsm.tif"


def tile_path(city_id: str, tile_id: str, ext: str) -> str:
    return f"tiles/{city_id}/{tile_id}.{ext}"


def sample_dir(view: str, city_id: str, block_id: str) -> str:
    return f"{view}/{city_id}/{block_id}"
