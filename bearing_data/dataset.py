"""Reading a built dataset: its recipe, its cities, their records and images, a split's rows.

Every command that opens an existing dataset goes through here, so the layout is read one way
(``layout`` names the paths) and a missing piece gives the same actionable error everywhere.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.io.codecs import fast_json_loads, json_bytes
from bearing_data.io.manifest import read_manifest
from bearing_data.io.staging import relkey, resolves_inside
from bearing_data.recipes import Recipe, parse_recipe
from bearing_data.sources.city import (
    CityImage,
    FitPolicy,
    NodataPolicy,
    QueryImage,
    geotiff_georeference,
    load_city,
)

__all__ = [
    "SPLIT_CHOICES",
    "city_ids",
    "dataset_city_size",
    "dataset_file",
    "dataset_files",
    "dataset_recipe",
    "load_dataset_city",
    "read_city_record",
    "read_sample_json",
    "select_split",
    "update_sample_json",
]

#: What ``--split`` accepts when reading rows: a split name, ``excluded`` or ``all``.
SPLIT_CHOICES: tuple[str, ...] = (*layout.SPLITS, layout.EXCLUDED, "all")


def city_ids(root: Path) -> list[str]:
    """Ids of the cities that have a record (``cities/{id}/city.json``), sorted."""
    return sorted(p.parent.name for p in (root / layout.CITIES_DIR).glob(f"*/{layout.CITY_JSON}"))


def _escapes(root: Path, rel: str, table: str) -> DatasetError:
    if not str(rel).strip("/."):
        return DatasetError(f"{table} has an empty file path ({rel!r})", f"fix the path in {table}")
    target = os.path.realpath(os.path.join(root, rel))
    return DatasetError(
        f"the dataset refers to '{rel}', which resolves outside the dataset root "
        f"('{target}', not under '{os.path.realpath(root)}')",
        f"copy the file into the dataset or fix the path in {table}",
    )


def dataset_files(root: Path, rels: Iterable[str], *, table: str = layout.METADATA) -> list[Path]:
    """The files that dataset-relative paths (as a table of ``table`` names them) stand for,
    each refused with a DatasetError naming it when it leaves the dataset root: an absolute
    path, a ``..``, or a symbolic link (of the file or of a folder on the way) out of it.

    Every command that hands dataset files to others (publish, export-reference, augment)
    checks them here before it writes anything, whatever ``--force`` says: a file outside the
    dataset never leaves through it.
    """
    top = os.path.realpath(root)
    folders: dict[str, str] = {}
    paths: list[Path] = []
    for rel in rels:
        try:
            key = relkey(rel)
        except OutputPathError:
            raise _escapes(root, rel, table) from None
        path = root / key
        if not resolves_inside(path, top, folders):
            raise _escapes(root, rel, table)
        paths.append(path)
    return paths


def dataset_file(root: Path, rel: str, *, table: str = layout.METADATA) -> Path:
    """The file a dataset-relative path stands for, checked by :func:`dataset_files`."""
    return dataset_files(root, (rel,), table=table)[0]


def dataset_recipe(root: Path) -> Recipe:
    """The recipe a dataset was tiled with (from its manifest)."""
    manifest = read_manifest(root)
    if "recipe" not in manifest:
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json with a recipe)",
            "run 'bearing-data tile' or 'bearing-data build' to create one",
        )
    data = dict(manifest["recipe"])
    for city in data.get("cities", []):
        city.pop("dsm", None)
    return parse_recipe(data, root, source=f"manifest of '{root}'")


def read_city_record(root: Path, city_id: str) -> dict[str, Any]:
    """``cities/{id}/city.json`` of a dataset, with a clear error when it is missing."""
    path = root / layout.city_record(city_id)
    if not path.is_file():
        raise DatasetError(
            f"dataset '{root}' has no city '{city_id}' ({layout.city_record(city_id)} is missing)",
            "run 'bearing-data tile CITY --out DATASET' or 'bearing-data build' first",
        )
    record: dict[str, Any] = json.loads(path.read_text())
    return record


def dataset_city_size(root: Path, city_id: str) -> tuple[int, int]:
    """Width and height of a city stored in a dataset, from its GeoTIFF header (no pixels
    decoded; a damaged image is reported by whoever decodes it)."""
    georef = geotiff_georeference(root / read_city_record(root, city_id)["image"])
    return georef.width, georef.height


def load_dataset_city(
    root: Path, city_id: str, *, with_dsm: bool = True
) -> tuple[CityImage, dict[str, Any]]:
    """Reopen a city stored in a dataset (its ingested image and, unless ``with_dsm`` is
    false, its DSM) with its record."""
    record = read_city_record(root, city_id)
    dsm = record.get("dsm") if with_dsm else None
    tile_size = int(record["grid"]["tile_size"])
    city = load_city(
        root / record["image"],
        city_id,
        tile_size=tile_size,
        fit=FitPolicy(),
        nodata=NodataPolicy(),
        dsm_path=(root / dsm) if dsm else None,
    )
    if record.get("query") is not None:  # the second epoch, stored on the same grid
        q_dsm = record["query"].get("dsm") if with_dsm else None  # a synthetic epoch's own
        q = load_city(root / record["query"]["image"], city_id, tile_size=tile_size,
                      dsm_path=(root / q_dsm) if q_dsm else None)  # fmt: skip
        city = replace(city, query=QueryImage(q.rgb, q.valid, record["query"], dsm=q.dsm))
    return city, record


def select_split(meta: pd.DataFrame, split: str) -> pd.DataFrame:
    """Rows of ``metadata.csv`` in a split; ``all`` keeps every row."""
    if split not in SPLIT_CHOICES:
        raise ParameterError(
            f"--split '{split}' is not a split", f"use one of {', '.join(SPLIT_CHOICES)}"
        )
    if split == "all":
        return meta
    if layout.SPLIT_COLUMN not in meta.columns:
        raise DatasetError(
            "metadata.csv has no 'split' column",
            "run 'bearing-data split DATASET' first, or pass --split all to use every sample",
        )
    rows = meta[meta[layout.SPLIT_COLUMN].astype(str) == split]
    if rows.empty:
        present = ", ".join(sorted(meta[layout.SPLIT_COLUMN].dropna().astype(str).unique()))
        raise DatasetError(
            f"the dataset has no samples in split '{split}'",
            f"choose from {present or 'none'} or --split all",
        )
    return rows


def read_sample_json(root: Path, rel: str) -> dict[str, Any]:
    """The per-sample JSON record at ``rel`` (a ``json_path`` of ``metadata.csv``)."""
    data = (root / rel).read_bytes()
    try:
        record: dict[str, Any] = fast_json_loads(data)
    except ValueError:
        record = json.loads(data)
    return record


def update_sample_json(record: dict[str, Any], section: str, value: Any) -> bytes:
    """Set one section of a sample's JSON record (``None`` removes it) and return the bytes
    every sample JSON is written as. The one way commands add ``uav``, ``weather``, ...; a
    section already present keeps its place in the record, a new one goes last."""
    if value is None:
        record.pop(section, None)
    else:
        record[section] = value
    return json_bytes(record)
