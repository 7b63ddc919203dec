"""What Croissant and STAC say about a dataset, read once: its tables, views, cities (CRS,
transform, WGS84 footprint), licence, citation and responsible-AI statements.

Every file either document names or hashes comes through :func:`bearing_data.dataset.
dataset_files`, so a table path with ``..`` or a symbolic link out of the dataset is refused
(naming the file) before anything is written.
"""

from __future__ import annotations

import importlib
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import ModuleType
from typing import Any

import numpy as np
import pandas as pd

from bearing_data import __version__, layout
from bearing_data.dataset import city_ids, dataset_files, read_city_record
from bearing_data.errors import DatasetError, MissingDependencyError, ParameterError
from bearing_data.io.codecs import hash_file
from bearing_data.io.manifest import read_manifest
from bearing_data.io.tables import infer_column_kind
from bearing_data.schemas import load_schema
from bearing_data.sources.georef import Georeference, normalize_lon

__all__ = [
    "CITATION",
    "EXTRA",
    "PAPER_TITLE",
    "VIEW_COLUMNS",
    "CityInfo",
    "DatasetInfo",
    "acquisition_dates",
    "check_license",
    "column_kinds",
    "file_sha256",
    "import_optional",
    "load_info",
    "rai_statements",
]

#: The optional extra that brings mlcroissant and pystac.
EXTRA = "metadata"
PAPER_TITLE = (
    "Beyond Matching to Tiles: Bridging Unaligned Aerial and Satellite Views for "
    "Vision-Only UAV Navigation"
)
#: BibTeX of the paper that defines the dataset layout (CVPR 2026, paper 9732).
CITATION = (
    "@inproceedings{liu2026bearinguav,\n"
    f"  title = {{{PAPER_TITLE}}},\n"
    "  author = {Liu, Kejia and Zhou, Haoyang and Xu, Ruoyu and Wang, Peicheng and "
    "Song, Mingli and Zhang, Haofei},\n"
    "  booktitle = {Proceedings of the IEEE/CVF Conference on Computer Vision and Pattern "
    "Recognition (CVPR)},\n"
    "  year = {2026}\n"
    "}"
)
#: Views of a sample: record-set name -> the metadata.csv column holding its image.
VIEW_COLUMNS: dict[str, str] = {
    "satellite-view": "sat_path",
    "query-view": "query_path",
    "uav-view": "uav_path",
}
#: Points per image edge of a city's WGS84 footprint (the edges of a projected image
#: curve slightly in lon/lat).
_EDGE_POINTS = 8


_LICENSE_RE = re.compile(r"^[a-z0-9][a-z0-9.+-]*$")


def check_license(license: str) -> str:
    """``license`` if it is a lower-case licence id (as the Hub and SPDX write them)."""
    if not _LICENSE_RE.match(license):
        raise ParameterError(
            f"--license '{license}' is not a licence identifier",
            "give a lower-case id such as cc-by-4.0, cc-by-nc-4.0, mit or other",
        )
    return license


def import_optional(module: str) -> ModuleType:
    """``mlcroissant`` or ``pystac``, or a MissingDependencyError naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependencyError(module, EXTRA) from None


@dataclass(frozen=True)
class CityInfo:
    """One city as both documents describe it (paths relative to the dataset root)."""

    city_id: str
    georef: Georeference
    record: dict[str, Any]
    files: dict[str, str]  # role (image, dsm, sidecar, record) -> dataset path

    @property
    def epsg(self) -> int | None:
        epsg = self.georef.crs.to_epsg()
        return int(epsg) if epsg is not None else None

    @property
    def crs_name(self) -> str:
        """``EPSG:nnnn``, or the CRS's WKT name when it has no EPSG code."""
        return f"EPSG:{self.epsg}" if self.epsg is not None else str(self.georef.crs.name)

    @property
    def transform(self) -> list[float]:
        """The affine pixel -> CRS transform, rasterio order ``[a, b, c, d, e, f]``."""
        t = self.georef.transform
        return [float(v) for v in (t.a, t.b, t.c, t.d, t.e, t.f)]

    def ring(self) -> list[list[float]]:
        """The image outline in WGS84 ``[lon, lat]``, closed, counter-clockwise, lon in
        [-180, 180)."""
        w, h = self.georef.width, self.georef.height
        s = np.linspace(0.0, 1.0, _EDGE_POINTS, endpoint=False)
        # top-left -> bottom-left -> bottom-right -> top-right: counter-clockwise on a map
        xs = np.concatenate([np.zeros_like(s), s * w, np.full_like(s, w), (1 - s) * w])
        ys = np.concatenate([s * h, np.full_like(s, h), (1 - s) * h, np.zeros_like(s)])
        return lonlat_ring(self.georef, xs, ys)

    def bbox(self) -> list[float]:
        """``[west, south, east, north]`` of :meth:`ring`."""
        return ring_bbox(self.ring())


def lonlat_ring(georef: Georeference, xs: Any, ys: Any) -> list[list[float]]:
    """Pixel points as a closed WGS84 ring of ``[lon, lat]`` (lon in [-180, 180))."""
    lon, lat = georef.pixel_to_lonlat(np.asarray(xs, float), np.asarray(ys, float))
    lon = normalize_lon(lon)
    pts = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    return [*pts, pts[0]]


def ring_bbox(ring: Iterable[list[float]]) -> list[float]:
    pts = np.asarray(list(ring), float)
    return [
        float(pts[:, 0].min()),
        float(pts[:, 1].min()),
        float(pts[:, 0].max()),
        float(pts[:, 1].max()),
    ]


@dataclass
class DatasetInfo:
    """A dataset's tables (as text), views, cities and the files both documents list."""

    root: Path
    manifest: dict[str, Any]
    name: str
    description: str
    meta: pd.DataFrame
    tiles: pd.DataFrame
    views: dict[str, str]  # record set -> path column, views present (non-empty column)
    cities: list[CityInfo]
    tables: list[str]  # dataset-level files: manifest, tables, split files
    has_split: bool
    notes: list[str] = field(default_factory=list)

    @property
    def splits(self) -> list[str]:
        """Split names present, in split order (``excluded`` last)."""
        if not self.has_split:
            return []
        present = set(self.meta[layout.SPLIT_COLUMN])
        return [s for s in (*layout.SPLITS, layout.EXCLUDED) if s in present]


def _dict(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else {}


def _table(root: Path, name: str) -> pd.DataFrame:
    path = dataset_files(root, [name], table=layout.MANIFEST)[0]
    if not path.is_file():
        raise DatasetError(
            f"'{path}' is missing", "build the dataset first (bearing-data build / tile / sample)"
        )
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def _city(root: Path, city_id: str) -> CityInfo:
    dataset_files(root, [layout.city_record(city_id)], table=layout.MANIFEST)
    record = read_city_record(root, city_id)
    files = {"record": layout.city_record(city_id)}
    for role in ("image", "dsm", "sidecar"):
        if isinstance(record.get(role), str) and record[role]:
            files[role] = record[role]
    paths = dataset_files(root, files.values(), table=layout.city_record(city_id))
    for rel, path in zip(files.values(), paths, strict=True):
        if not path.is_file():
            raise DatasetError(f"'{rel}' of city '{city_id}' is missing", "rebuild the dataset")
    return CityInfo(city_id, Georeference.from_record(record["georeference"]), record, files)


def _check_paths(root: Path, meta: pd.DataFrame, tiles: pd.DataFrame) -> None:
    """Refuse any path of the tables that leaves the dataset (a ``..`` or a link out)."""
    for column in meta.columns:
        if column.endswith("_path"):
            dataset_files(root, (p for p in dict.fromkeys(meta[column]) if p))
    dataset_files(root, (p for p in dict.fromkeys(tiles["path"]) if p), table=layout.TILES_TABLE)


def load_info(root: Path) -> DatasetInfo:
    """Read what the documents describe (DatasetError for a folder that is no dataset, a
    missing table, or a path that leaves the dataset root)."""
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "give the folder made by 'bearing-data build'",
        )
    manifest = read_manifest(root)
    meta = _table(root, layout.METADATA)
    tiles = _table(root, layout.TILES_TABLE)
    missing = [c for c in ("sample_id", "city_id", "sat_path") if c not in meta.columns]
    if missing or not {"tile_id", "path"} <= set(tiles.columns):
        raise DatasetError(
            f"{layout.METADATA} or {layout.TILES_TABLE} lacks its id or path columns",
            "rebuild the dataset",
        )
    _check_paths(root, meta, tiles)
    views = {
        name: col
        for name, col in VIEW_COLUMNS.items()
        if col in meta.columns and (meta[col] != "").any()
    }
    tables = [layout.MANIFEST, layout.METADATA, layout.TILES_TABLE, layout.BLOCKS_TABLE]
    tables += [layout.split_table(s) for s in layout.SPLITS] + [layout.LEAKAGE_JSON]
    tables = [t for t, p in zip(tables, dataset_files(root, tables), strict=True) if p.is_file()]
    recipe = _dict(manifest.get("recipe"))
    return DatasetInfo(
        root=root,
        manifest=manifest,
        name=str(recipe.get("name") or root.resolve().name),
        description=str(recipe.get("description") or ""),
        meta=meta,
        tiles=tiles,
        views=views,
        cities=[_city(root, c) for c in city_ids(root)],
        tables=tables,
        has_split=layout.SPLIT_COLUMN in meta.columns,
    )


def file_sha256(root: Path, rel: str) -> str:
    """sha256 of a dataset file, its path checked by ``dataset_files`` first."""
    return hash_file(dataset_files(root, [rel], table=layout.MANIFEST)[0])


def column_kinds(df: pd.DataFrame, schema_name: str) -> dict[str, str]:
    """Column -> ``int64``, ``float64``, ``bool`` or ``string``: the table's JSON Schema type,
    else inferred from the values (as publishing types them)."""
    kinds = {"integer": "int64", "number": "float64", "boolean": "bool", "string": "string"}
    props = load_schema(schema_name).get("properties", {})
    out: dict[str, str] = {}
    for name in df.columns:
        prop = props.get(name)
        t = prop.get("type") if isinstance(prop, dict) else None
        t = next((x for x in t if x != "null"), "string") if isinstance(t, list) else t
        out[name] = kinds.get(str(t)) or infer_column_kind(df[name].to_numpy(dtype=str))
    return out


def column_description(schema_name: str, column: str) -> str:
    prop = load_schema(schema_name).get("properties", {}).get(column)
    return str(prop.get("description", "")) if isinstance(prop, dict) else ""


def _sources(info: DatasetInfo) -> str:
    parts = []
    for city in info.cities:
        src = _dict(city.record.get("source"))
        kind = str(src.get("kind", "file"))
        name = src.get("name") or ""
        what = f"{kind} image {PurePosixPath(str(name)).name}" if name else f"{kind} image"
        parts.append(
            f"{city.city_id}: {what} ({city.crs_name}, {city.georef.width}x"
            f"{city.georef.height} px, {city.record.get('gsd_m', 0):.3g} m/px)"
        )
    return "; ".join(parts)


def acquisition_dates(info: DatasetInfo) -> list[str]:
    """ISO dates (``YYYY-MM-DD``) of the cities whose sidecar records one (``time``), sorted."""
    dates = set()
    for city in info.cities:
        rel = city.files.get("sidecar")
        if rel is None:
            continue
        raw = str(json.loads((info.root / rel).read_text()).get("time") or "")
        if re.fullmatch(r"\d{8}", raw):
            dates.add(f"{raw[:4]}-{raw[4:6]}-{raw[6:]}")
    return sorted(dates)


def rai_statements(info: DatasetInfo) -> dict[str, Any]:
    """The Croissant responsible-AI fields (``rai:...``), stated from the dataset's facts."""
    n = len(info.meta)
    uav = int((info.meta["uav_path"] != "").sum()) if "uav_path" in info.meta else 0
    leak = ""
    leakage = info.root / layout.LEAKAGE_JSON
    if layout.LEAKAGE_JSON in info.tables:
        report = json.loads(leakage.read_text())
        leak = f" The split strategy is '{report.get('strategy')}'; see {layout.LEAKAGE_JSON}."
    dates = acquisition_dates(info)
    return {
        **({"data_collection_timeframe": [dates[0], dates[-1]]} if dates else {}),
        "data_collection": (
            f"Built with bearing-data {info.manifest.get('package_version', __version__)} from "
            f"{len(info.cities)} city image(s): {_sources(info)}. Each sample is a pose drawn "
            "inside a block of 2x2 tiles (or given), cut from the city image as a satellite-view "
            "patch; UAV views are rendered from the image and its DSM or attached photos."
        ),
        "data_collection_type": "Derived from remote-sensing imagery (and synthetic images).",
        "data_collection_raw_data": "The city images under cities/ (rsi.tif, with dsm.tif).",
        "data_collection_missing_data": (
            "Nodata pixels of a city image are masked; each sample records its nodata_fraction "
            "and outside_fraction."
        ),
        "data_preprocessing_protocol": (
            "City images are cropped to whole tiles, put north-up (or onto a metric grid) and "
            "tiled; patches are warped per pose at sub-pixel centres (CONVENTIONS section 3)."
        ),
        "data_annotation_protocol": (
            "Labels (x_norm, y_norm, heading, theta, x_cosa, y_sina, lon/lat, tile IoUs) are "
            "computed geometrically from each pose; no human annotation."
        ),
        "data_annotation_platform": f"bearing-data {__version__}",
        "machine_annotation_tools": f"bearing-data {__version__} (pyproj, rasterio, OpenCV)",
        "annotations_per_item": "One pose label per sample (position and heading).",
        "data_biases": (
            f"{n} samples from {len(info.cities)} city/cities ({uav} with a UAV view): the "
            "scenes cover only these areas, seasons and sensors, and neighbouring samples share "
            "tiles and overlap, so random splits leak between train and test." + leak
        ),
        "data_use_cases": (
            "Training and evaluating UAV-to-satellite cross-view localization and heading "
            "estimation (Bearing-UAV and baselines); not for identifying people or property."
        ),
        "data_limitations": (
            "Rendered UAV views approximate real photos (DSM parallax, photometric gap); "
            "synthetic cities are not real places."
        ),
        "data_social_impact": (
            "Supports GNSS-denied UAV navigation research; the same methods could serve "
            "surveillance or military uses."
        ),
        "personal_sensitive_information": (
            "bearing-data records no personal data. Overhead imagery at sub-metre resolution "
            "can show people, vehicles and private property: the publisher must check the "
            "source imagery's licence and privacy rules."
        ),
        "data_release_maintenance_plan": (
            "Rebuilt from its recipe (manifest.json) with bearing-data; versions follow the "
            "recipe and package version."
        ),
    }
