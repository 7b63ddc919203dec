"""stac: the catalog reads back with pystac, validates against the JSON Schemas pystac ships
(offline), every link and asset resolves, and the projection, raster, footprint and split
regions match independent reads (rasterio, pyproj, pandas)."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import pandas as pd
import pystac
import pytest
import rasterio
from pyproj import Transformer

from bearing_data import layout
from bearing_data.metadata.stac import write_stac


@pytest.fixture(scope="module")
def catalog(meta_ds: Path, tmp_path_factory: pytest.TempPathFactory) -> pystac.Catalog:
    out = tmp_path_factory.mktemp("stac") / "cat"
    report = write_stac(meta_ds, out, license="cc-by-4.0")
    assert (report.items, report.label_items) == (2, 2)
    collection = pystac.read_file(str(out / "collection.json"))  # a Collection is a Catalog
    assert isinstance(collection, pystac.Collection)
    return collection


def _to_wgs(path: Path) -> tuple[Any, Transformer]:
    with rasterio.open(path) as src:
        return src.transform, Transformer.from_crs(src.crs, 4326, always_xy=True)


def test_validates_offline_and_round_trips(catalog: pystac.Catalog) -> None:
    catalog.validate()
    assert catalog.validate_all() == 4
    item = next(i for i in catalog.get_items(recursive=True) if i.id == "m1bc")
    broken = copy.deepcopy(item.to_dict())
    broken["properties"]["proj:shape"] = "768 x 768"
    with pytest.raises(pystac.errors.STACValidationError):  # the validator does check
        pystac.Item.from_dict(broken).validate()
    assert catalog.license == "cc-by-4.0"
    assert "Beyond Matching to Tiles" in catalog.extra_fields["sci:citation"]


def test_every_link_and_asset_resolves(catalog: pystac.Catalog, meta_ds: Path) -> None:
    seen = 0
    for obj in [catalog, *catalog.get_items(recursive=True)]:
        for link in obj.links:
            href = link.get_absolute_href()
            assert href is not None and os.path.isfile(href), (obj.id, link.rel, href)
            seen += 1
        for asset in obj.assets.values():
            href = asset.get_absolute_href()
            assert href is not None and os.path.isfile(href), (obj.id, asset.href)
            assert not os.path.isabs(asset.href), asset.href  # relative in the JSON
            seen += 1
    assert seen > 20
    item = catalog.get_item("m1bc", recursive=True)
    assert item is not None
    image = Path(item.assets["image"].get_absolute_href() or "")
    assert image.resolve() == (meta_ds / layout.city_image("m1bc")).resolve()


@pytest.mark.parametrize("city", ["m1bc", "m2bc"])
def test_city_item_matches_rasterio(catalog: pystac.Catalog, meta_ds: Path, city: str) -> None:
    item = catalog.get_item(city, recursive=True)
    assert item is not None
    with rasterio.open(meta_ds / layout.city_image(city)) as src:
        t, crs, w, h, dtypes = src.transform, src.crs, src.width, src.height, src.dtypes
    p = item.properties
    assert p["proj:code"] == f"EPSG:{crs.to_epsg()}"
    assert p["proj:transform"] == pytest.approx(list(t)[:6])
    assert p["proj:shape"] == [h, w]
    bands = item.assets["image"].extra_fields["raster:bands"]
    assert [b["data_type"] for b in bands] == list(dtypes)
    with rasterio.open(meta_ds / layout.city_dsm(city)) as dsm:
        assert item.assets["dsm"].extra_fields["raster:bands"][0]["data_type"] == dsm.dtypes[0]
    to_wgs = Transformer.from_crs(crs, 4326, always_xy=True)
    ring = item.geometry["coordinates"][0]  # type: ignore[index]
    assert ring[0] == ring[-1]
    for x, y in ((0, 0), (0, h), (w, h), (w, 0)):
        lon, lat = to_wgs.transform(*(t @ (x, y)))
        assert any(abs(a - lon) < 1e-9 and abs(b - lat) < 1e-9 for a, b in ring), (x, y)
    assert all(-180 <= lon < 180 for lon, _ in ring)
    for asset, rel in (("tiles-table", layout.TILES_TABLE), ("metadata-table", layout.METADATA)):
        href = item.assets[asset].get_absolute_href() or ""
        assert Path(href).resolve() == (meta_ds / rel).resolve()


@pytest.mark.parametrize("city", ["m1bc", "m2bc"])
def test_split_regions(catalog: pystac.Catalog, meta_ds: Path, city: str) -> None:
    item = catalog.get_item(f"{city}-splits", recursive=True)
    assert item is not None
    assert item.properties["label:type"] == "vector"
    source = item.get_single_link("source")
    assert source is not None and Path(source.get_absolute_href() or "").parent.name == city
    regions = json.loads(Path(item.assets["labels"].get_absolute_href() or "").read_text())
    meta = pd.read_csv(meta_ds / layout.METADATA, dtype=str)
    meta = meta[meta["city_id"] == city]
    record = json.loads((meta_ds / layout.city_record(city)).read_text())
    tile, half = record["grid"]["tile_size"], record["grid"]["sampling_half"]
    t, to_wgs = _to_wgs(meta_ds / layout.city_image(city))
    for feature in regions["features"]:
        split = feature["properties"]["split"]
        part = meta[meta["split"] == split]
        blocks = sorted(
            {(int(x), int(y)) for x, y in zip(part["block_x"], part["block_y"], strict=True)}
        )
        polygons = feature["geometry"]["coordinates"]
        assert feature["properties"]["samples"] == len(part)
        assert len(polygons) == len(blocks)
        bx, by = blocks[0]
        lon, lat = to_wgs.transform(*(t @ (tile * (bx + 1) - half, tile * (by + 1) - half)))
        assert polygons[0][0][0] == pytest.approx([lon, lat], abs=1e-9)
    assert sorted(f["properties"]["split"] for f in regions["features"]) == sorted(
        set(meta["split"])
    )
