"""Shared fixtures: small synthetic city images (GeoTIFF, reference-layout JPEG + sidecar).

The writers are plain functions, offered to tests as fixtures of the same names (request
``make_geotiff`` and call it); test modules should not ``import conftest``, which only works
under some pytest import modes.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import rasterio
from affine import Affine
from numpy.typing import NDArray
from PIL import Image
from rasterio.errors import NotGeoreferencedWarning

from bearing_data.sources.georef import Georeference
from bearing_data.sources.reference import reference_name, sidecar_from_georeference

# Commands default to one worker per core; tests run in one process unless they ask for more
# (each pool start costs a second or two, and tests compare worker counts explicitly).
os.environ.setdefault("BEARING_DATA_WORKERS", "1")

#: Tokyo, the reference layout's example city (CONVENTIONS section 1).
TOKYO_LAT = 35.67091338738739
TOKYO_LNG = 139.69289911300856
#: Upper-left corner of the test GeoTIFFs in EPSG:32654 (UTM 54N, near Tokyo).
UTM_ORIGIN = (380_000.0, 3_950_000.0)


def smooth_rgb(
    height: int, width: int | None = None, *, seed: int = 0, cell: int = 8
) -> NDArray[np.uint8]:
    """A (H, W, 3) uint8 image of smooth random texture (random noise upsampled bicubically).

    Smooth so that JPEG round trips stay close to the original pixels.
    """
    width = height if width is None else width
    rng = np.random.default_rng(seed)
    coarse = rng.integers(40, 216, (max(2, height // cell), max(2, width // cell), 3), np.uint8)
    big = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    return np.ascontiguousarray(np.clip(big, 0, 255).astype(np.uint8))


def make_geotiff(
    path: Path,
    size: int = 768,
    crs: str | None = "EPSG:32654",
    *,
    width: int | None = None,
    height: int | None = None,
    gsd: float = 0.25,
    origin: tuple[float, float] = UTM_ORIGIN,
    seed: int = 0,
    rgb: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    """Write a smooth random 3-band uint8 GeoTIFF, north-up; return its (H, W, 3) pixels.

    ``crs=None`` writes a GeoTIFF without CRS or geotransform (not georeferenced).
    """
    w = width or size
    h = height or size
    pixels = smooth_rgb(h, w, seed=seed) if rgb is None else rgb
    profile: dict[str, Any] = {
        "driver": "GTiff",
        "width": w,
        "height": h,
        "count": 3,
        "dtype": "uint8",
    }
    if crs is not None:
        profile["crs"] = crs
        profile["transform"] = Affine(gsd, 0.0, origin[0], 0.0, -gsd, origin[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(path, "w", **profile) as ds:
            ds.write(np.moveaxis(pixels, -1, 0))
    return pixels


def make_jpeg(
    path: Path,
    size: int = 768,
    *,
    width: int | None = None,
    height: int | None = None,
    seed: int = 0,
    frame: int = 0,
    rgb: NDArray[np.uint8] | None = None,
) -> NDArray[np.uint8]:
    """Write a smooth random RGB JPEG (quality 95), ``frame`` px of pure black around it.

    Returns the pixels as decoded from the written file (what a reader of the JPEG gets).
    """
    w = width or size
    h = height or size
    pixels = smooth_rgb(h, w, seed=seed) if rgb is None else rgb.copy()
    if frame:
        pixels[:frame] = 0
        pixels[-frame:] = 0
        pixels[:, :frame] = 0
        pixels[:, -frame:] = 0
    Image.fromarray(pixels).save(path, quality=95)
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


@dataclass(frozen=True)
class ReferenceCity:
    """A reference-layout city on disk: JPEG, sidecar JSON, the sidecar, decoded JPEG pixels."""

    image: Path
    sidecar_path: Path
    sidecar: dict[str, Any]
    rgb: NDArray[np.uint8]

    def write_sidecar(self, data: dict[str, Any]) -> None:
        """Replace the sidecar file's content (to test broken sidecars)."""
        self.sidecar_path.write_text(json.dumps(data, indent=2))


def make_reference_city(
    folder: Path,
    size: int = 768,
    *,
    lat: float = TOKYO_LAT,
    lng: float = TOKYO_LNG,
    gsd: float = 0.25,
    alt: float = 1791.95,
    seed: int = 0,
    frame: int = 0,
) -> ReferenceCity:
    """A JPEG named ``{lat}_{lng}_{alt}_{h}_{w}_4326_city.jpg`` plus its sidecar JSON.

    The lon/lat grid is linear (the reference layout's), ``gsd`` metres per pixel at the centre.
    """
    probe = Georeference.from_reference_grid(lat, lng, 1.0, 1.0, 1, 1)
    m_lng, m_lat = probe.meters_per_degree(lng, lat)
    georef = Georeference.from_reference_grid(
        lat, lng, gsd / float(m_lat), gsd / float(m_lng), size, size
    )
    stem = reference_name(lat, lng, alt, size * gsd, size * gsd)
    image = folder / f"{stem}.jpg"
    folder.mkdir(parents=True, exist_ok=True)
    rgb = make_jpeg(image, size, seed=seed, frame=frame)
    sidecar = sidecar_from_georeference(georef, image.name, alt=alt, time="20240101")
    sidecar_path = image.with_suffix(".json")
    sidecar_path.write_text(json.dumps(sidecar, indent=2))
    return ReferenceCity(image, sidecar_path, sidecar, rgb)


def tree(root: Path) -> list[str]:
    """Sorted recursive listing (POSIX relative paths, folders with a trailing '/')."""
    if not root.exists():
        return []
    return sorted(
        p.relative_to(root).as_posix() + ("/" if p.is_dir() else "") for p in root.rglob("*")
    )


def file_hashes(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, by POSIX relative path (byte-identity checks)."""
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


# --------------------------------------------------------------------------- fixtures
# The writers as fixtures of the same names: test modules cannot rely on importing conftest.
@pytest.fixture(name="make_geotiff")
def _make_geotiff_fixture() -> Callable[..., NDArray[np.uint8]]:
    """:func:`make_geotiff`."""
    return make_geotiff


@pytest.fixture(name="make_jpeg")
def _make_jpeg_fixture() -> Callable[..., NDArray[np.uint8]]:
    """:func:`make_jpeg`."""
    return make_jpeg


@pytest.fixture(name="make_reference_city")
def _make_reference_city_fixture() -> Callable[..., ReferenceCity]:
    """:func:`make_reference_city`."""
    return make_reference_city


@pytest.fixture(name="file_hashes", scope="session")
def _file_hashes_fixture() -> Callable[[Path], dict[str, str]]:
    """:func:`file_hashes`."""
    return file_hashes


@pytest.fixture(name="tree")
def _tree_fixture() -> Callable[[Path], list[str]]:
    """:func:`tree`."""
    return tree


@pytest.fixture
def small_geotiff(tmp_path: Path) -> Path:
    """A 768x768 px GeoTIFF in EPSG:32654 at 0.25 m/px (3x3 tiles of 256 px, 2x2 blocks)."""
    path = tmp_path / "inputs" / "city.tif"
    path.parent.mkdir(parents=True, exist_ok=True)
    make_geotiff(path)
    return path


@pytest.fixture
def reference_city(tmp_path: Path) -> ReferenceCity:
    """A 768x768 px reference-layout JPEG + sidecar near Tokyo at 0.25 m/px."""
    return make_reference_city(tmp_path / "inputs")


# The README's test command installs every extra the suite needs; a test module skipped because
# one of them failed to import would hide untested code, so the skip counts as a failure.
# BEARING_DATA_ALLOW_MISSING_EXTRAS=1 restores the skip (a partial install, on purpose).
pytest_plugins = ["pytester"]
TEST_EXTRA_FIX = 'pip install torch==2.13.0 && pip install -e ".[test]"'


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Any:
    """Turn a collection skip for a missing import into a failure that names the install."""
    outcome = yield
    report = outcome.get_result()
    if (
        report.skipped
        and "could not import" in str(report.longrepr)
        and os.environ.get("BEARING_DATA_ALLOW_MISSING_EXTRAS") != "1"
    ):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"{reason}: the test extra is not fully installed; run {TEST_EXTRA_FIX}"
