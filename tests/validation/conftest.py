"""Fixtures of the validation tests: a tiny dataset (a 768x768 GeoTIFF in EPSG:32654: 3x3 tiles,
2x2 blocks, 6 poses per block) built once through the library, its reference export, and fresh
copies of its documents.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import rasterio
from affine import Affine

from bearing_data import layout
from bearing_data.build import sample_dataset, tile_into
from bearing_data.export import export_reference
from bearing_data.io.tables import read_table
from bearing_data.recipes import parse_recipe

CITY = "01bc"
PER_BLOCK = 6


def _write_city_tif(path: Path, seed: int = 0) -> None:
    """A 768x768 3-band uint8 GeoTIFF (UTM 54N, 0.25 m/px) with a random smooth texture."""
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0, 255, (24, 24, 3)).astype(np.float32)
    smooth = cv2.resize(coarse, (768, 768), interpolation=cv2.INTER_CUBIC)
    detail = cv2.GaussianBlur(rng.normal(0, 12, (768, 768, 3)).astype(np.float32), (0, 0), 2.0)
    img = np.clip(smooth + detail, 0, 255).astype(np.uint8).transpose(2, 0, 1)
    with rasterio.open(
        path, "w", driver="GTiff", width=768, height=768, count=3, dtype="uint8",
        crs="EPSG:32654", transform=Affine(0.25, 0.0, 384000.0, 0.0, -0.25, 3950000.0),
    ) as ds:  # fmt: skip
        ds.write(img)


@pytest.fixture(scope="session")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("schemas")
    tif = base / "city.tif"
    _write_city_tif(tif)
    root = base / "ds"
    recipe = parse_recipe(
        {"name": "schema-test", "cities": [{"id": CITY, "image": str(tif)}]}, base, source="test"
    )
    tile_into(recipe, root)
    sample_dataset(root, per_block=PER_BLOCK)
    return root


@pytest.fixture(scope="session")
def export(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export") / "ref"
    export_reference(dataset, out, paths="relative")
    return out


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _sample_paths(root: Path) -> list[str]:
    return list(read_table(root / layout.METADATA)["json_path"])


@pytest.fixture
def sample_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / _sample_paths(dataset)[0])
    return doc


@pytest.fixture
def city_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.city_record(CITY))
    return doc


@pytest.fixture
def sidecar_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.city_sidecar(CITY))
    return doc


@pytest.fixture
def manifest_doc(dataset: Path) -> dict[str, Any]:
    doc: dict[str, Any] = _json(dataset / layout.MANIFEST)
    return doc
