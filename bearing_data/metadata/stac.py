"""A STAC catalog of a dataset, built with ``pystac``: a Collection, an Item per city and a
label Item per city for its split regions.

City Items carry the projection extension (EPSG code or WKT2, affine transform, shape), the
raster extension (bands of the image and the DSM) and a WGS84 footprint (lon in [-180, 180)).
Their assets point at the dataset's own files by relative hrefs (nothing is copied), so the
catalog resolves offline as long as it stays where it was written relative to the dataset.
Split regions: per city and split, the sampling areas (block centre +- half a tile) of the
blocks that have samples in that split, as a GeoJSON FeatureCollection (label extension).
"""

from __future__ import annotations

import datetime as dt
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rasterio

from bearing_data import __version__, layout
from bearing_data.errors import OutputPathError
from bearing_data.io.codecs import json_bytes
from bearing_data.io.staging import check_output_root, staged
from bearing_data.metadata.describe import (
    CITATION,
    PAPER_TITLE,
    CityInfo,
    DatasetInfo,
    acquisition_dates,
    import_optional,
    load_info,
    lonlat_ring,
    ring_bbox,
)
from bearing_data.progress import NULL_PROGRESS, Progress

__all__ = ["UNKNOWN_TIME", "StacReport", "stac_catalog", "write_stac"]

#: The range a city Item spans when its acquisition date is unknown (STAC needs a datetime
#: or a range); the Item also says ``bearing_data:acquired: unknown``.
UNKNOWN_TIME = (
    dt.datetime(1, 1, 1, tzinfo=dt.UTC),
    dt.datetime(9999, 12, 31, 23, 59, 59, tzinfo=dt.UTC),
)
_GEOTIFF = "image/tiff; application=geotiff"
_TIME_KEYS = ("start_datetime", "end_datetime", "bearing_data:acquired")


@dataclass
class StacReport:
    """What :func:`write_stac` wrote."""

    out: Path
    items: int
    label_items: int
    files: int


def _id(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "dataset"


def _bands(pystac: Any, path: Path, unit: str | None = None) -> list[Any]:
    raster = import_optional("pystac.extensions.raster")
    with rasterio.open(path) as src:
        res = float(abs(src.transform.a))
        return [
            raster.RasterBand.create(
                data_type=raster.DataType(dtype),
                nodata=src.nodata,
                spatial_resolution=res,
                unit=unit,
            )
            for dtype in src.dtypes
        ]


def _asset(pystac: Any, href: Path | str, media: str, roles: list[str], title: str) -> Any:
    return pystac.Asset(href=str(href), media_type=media, roles=roles, title=title)


def _city_item(pystac: Any, info: DatasetInfo, city: CityInfo, date: str | None) -> Any:
    proj = import_optional("pystac.extensions.projection")
    raster = import_optional("pystac.extensions.raster")
    root = info.root.resolve()
    ring = city.ring()
    props: dict[str, Any] = {"gsd": float(city.record.get("gsd_m", 0.0)), "title": city.city_id}
    when = dt.datetime.fromisoformat(date).replace(tzinfo=dt.UTC) if date else None
    if when is None:
        props |= {
            "start_datetime": UNKNOWN_TIME[0].isoformat().replace("+00:00", "Z"),
            "end_datetime": UNKNOWN_TIME[1].isoformat().replace("+00:00", "Z"),
            "bearing_data:acquired": "unknown",
        }
    item = pystac.Item(
        id=city.city_id,
        geometry={"type": "Polygon", "coordinates": [ring]},
        bbox=ring_bbox(ring),
        datetime=when,
        properties=props,
    )
    ext = proj.ProjectionExtension.ext(item, add_if_missing=True)
    ext.apply(
        epsg=city.epsg,
        wkt2=None if city.epsg is not None else city.georef.crs.to_wkt(),
        transform=city.transform,
        shape=[city.georef.height, city.georef.width],
    )
    files = city.files
    image = _asset(pystac, root / files["image"], _GEOTIFF, ["data"], "City image (RSI)")
    item.add_asset("image", image)
    raster.RasterExtension.ext(image, add_if_missing=True).bands = _bands(
        pystac, root / files["image"]
    )
    if "dsm" in files:
        dsm = _asset(pystac, root / files["dsm"], _GEOTIFF, ["data", "elevation"], "DSM")
        item.add_asset("dsm", dsm)
        raster.RasterExtension.ext(dsm, add_if_missing=True).bands = _bands(
            pystac, root / files["dsm"], "metre"
        )
    item.add_asset(
        "record",
        _asset(
            pystac,
            root / files["record"],
            "application/json",
            ["metadata"],
            "City record (city.json)",
        ),
    )
    if "sidecar" in files:
        item.add_asset(
            "sidecar",
            _asset(
                pystac,
                root / files["sidecar"],
                "application/json",
                ["metadata"],
                "Reference-layout sidecar",
            ),
        )
    desc = f"rows with city_id {city.city_id}"
    item.add_asset(
        "tiles-table",
        _asset(
            pystac, root / layout.TILES_TABLE, "text/csv", ["metadata"], f"Tiles table ({desc})"
        ),
    )
    item.add_asset(
        "metadata-table",
        _asset(pystac, root / layout.METADATA, "text/csv", ["metadata"], f"Samples table ({desc})"),
    )
    return item


def _regions(info: DatasetInfo, city: CityInfo) -> dict[str, Any]:
    """GeoJSON FeatureCollection: per split, the sampling areas of its blocks in ``city``."""
    rows = info.meta[info.meta["city_id"] == city.city_id]
    grid = city.record["grid"]
    tile, half = int(grid["tile_size"]), float(grid["sampling_half"])
    features = []
    for split in info.splits:
        part = rows[rows[layout.SPLIT_COLUMN] == split]
        if part.empty:
            continue
        blocks = sorted(
            {(int(x), int(y)) for x, y in zip(part["block_x"], part["block_y"], strict=True)}
        )
        polygons = []
        for bx, by in blocks:
            cx, cy = tile * (bx + 1), tile * (by + 1)  # the block centre (CONVENTIONS 2)
            xs = np.array([cx - half, cx - half, cx + half, cx + half])
            ys = np.array([cy - half, cy + half, cy + half, cy - half])
            polygons.append([lonlat_ring(city.georef, xs, ys)])
        features.append(
            {
                "type": "Feature",
                "id": f"{city.city_id}-{split}",
                "geometry": {"type": "MultiPolygon", "coordinates": polygons},
                "properties": {"split": split, "samples": len(part), "blocks": len(blocks)},
            }
        )
    return {"type": "FeatureCollection", "features": features}


def _label_item(pystac: Any, info: DatasetInfo, city: CityInfo, city_item: Any) -> Any:
    label = import_optional("pystac.extensions.label")
    present = set(info.meta.loc[info.meta["city_id"] == city.city_id, layout.SPLIT_COLUMN])
    splits = [s for s in info.splits if s in present]
    item = pystac.Item(
        id=f"{city.city_id}-splits",
        geometry=city_item.geometry,
        bbox=city_item.bbox,
        datetime=city_item.datetime,
        properties={k: v for k, v in city_item.properties.items() if k in _TIME_KEYS},
    )
    ext = label.LabelExtension.ext(item, add_if_missing=True)
    ext.apply(
        label_description=f"Split regions of {city.city_id}: the sampling areas of the blocks "
        "with samples in each split (bearing-data split)",
        label_type=label.LabelType.VECTOR,
        label_properties=["split"],
        label_classes=[label.LabelClasses.create(classes=splits, name="split")],
        label_tasks=["segmentation"],
        label_methods=["automated"],
    )
    ext.add_source(city_item, title=f"City image of {city.city_id}")
    return item


def stac_catalog(info: DatasetInfo, out: Path, license: str) -> tuple[Any, dict[str, bytes]]:
    """The Collection with hrefs under ``out`` (assets relative to the dataset files), and
    the label GeoJSON files to write beside it (``out``-relative path -> bytes)."""
    pystac = import_optional("pystac")
    out = out.resolve()
    dates = dict.fromkeys(c.city_id for c in info.cities)
    for city in info.cities:
        found = acquisition_dates(DatasetInfo(**{**info.__dict__, "cities": [city]}))
        dates[city.city_id] = found[0] if found else None
    items = [_city_item(pystac, info, c, dates[c.city_id]) for c in info.cities]
    boxes = [i.bbox for i in items]
    overall = [
        min(b[0] for b in boxes),
        min(b[1] for b in boxes),
        max(b[2] for b in boxes),
        max(b[3] for b in boxes),
    ]
    known = sorted(d for d in dates.values() if d)
    span = (
        [
            dt.datetime.fromisoformat(known[0]).replace(tzinfo=dt.UTC),
            dt.datetime.fromisoformat(known[-1]).replace(tzinfo=dt.UTC),
        ]
        if (known and len(known) == len(dates))
        else [None, None]
    )
    collection = pystac.Collection(
        id=_id(info.name),
        title=info.name,
        description=(info.description or "A bearing-data UAV-to-satellite cross-view dataset")
        + f" (built with bearing-data {__version__}; layout of Bearing-UAV-90K: {PAPER_TITLE}).",
        extent=pystac.Extent(
            pystac.SpatialExtent([overall, *boxes] if len(boxes) > 1 else [overall]),
            pystac.TemporalExtent([span]),
        ),
        license=license,
    )
    sci = import_optional("pystac.extensions.scientific")
    sci.ScientificExtension.ext(collection, add_if_missing=True).citation = CITATION
    for rel in (layout.MANIFEST, layout.METADATA, layout.TILES_TABLE):
        media = "application/json" if rel.endswith(".json") else "text/csv"
        href = Path(os.path.relpath(info.root.resolve() / rel, out)).as_posix()
        collection.add_asset(rel.split(".")[0], _asset(pystac, href, media, ["metadata"], rel))
    extra: dict[str, bytes] = {}
    for city, item in zip(info.cities, items, strict=True):
        collection.add_item(item)
        if info.has_split:
            labels = _label_item(pystac, info, city, item)
            rel = f"{labels.id}/{labels.id}.geojson"
            extra[rel] = json_bytes(_regions(info, city), indent=True)
            labels.add_asset(
                "labels",
                _asset(pystac, out / rel, "application/geo+json", ["labels"], "Split regions"),
            )
            collection.add_item(labels)
    collection.normalize_hrefs(str(out))
    collection.make_all_asset_hrefs_relative()
    return collection, extra


def _check_out(root: Path, out: Path) -> None:
    """``out`` must be a new or empty folder outside the dataset (the dataset stays as built)."""
    check_output_root(out)
    r, o = root.resolve(), out.resolve()
    if o == r or r in o.parents or o in r.parents:
        raise OutputPathError(
            f"--out '{out}' is inside the dataset '{root}' or contains it",
            "choose a folder beside the dataset, e.g. DATASET-stac",
        )
    if out.is_dir() and any(out.iterdir()):
        raise OutputPathError(f"--out '{out}' is not empty", "choose a new or empty folder")


def write_stac(
    root: Path, out: Path, *, license: str = "other", progress: Progress | None = None
) -> StacReport:
    """Write the STAC catalog of ``root`` into ``out`` (new or empty, outside the dataset),
    all at once."""
    pystac = import_optional("pystac")
    progress = progress or NULL_PROGRESS
    _check_out(root, out)
    info = load_info(root)
    progress.start("describing cities", 1)
    collection, extra = stac_catalog(info, out, license)
    progress.advance(1)
    collection.catalog_type = pystac.CatalogType.SELF_CONTAINED
    top = out.resolve()
    documents: dict[str, bytes] = dict(extra)
    for obj in [collection, *collection.get_items(recursive=True)]:
        rel = Path(os.path.relpath(obj.get_self_href(), top)).as_posix()
        documents[rel] = json_bytes(obj.to_dict(include_self_link=False), indent=True)
    with staged(out) as stage:
        for rel, data in sorted(documents.items()):
            stage.write_bytes(rel, data)
    n_labels = sum(1 for rel in extra)
    return StacReport(out, len(info.cities), n_labels, len(documents))
