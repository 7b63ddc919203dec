"""``manifest.json``: the resolved recipe, package version, the software versions that made
the bytes, seeds, conventions, counts, and the size and sha256 of every file in the dataset
(schemas/manifest.schema.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bearing_data import __version__, layout, provenance
from bearing_data.errors import DatasetError
from bearing_data.geometry import P_SLOT_OFFSETS
from bearing_data.io.staging import Stage

__all__ = ["CONVENTIONS", "SEED_DERIVATION", "read_manifest", "update_manifest"]

SEED_DERIVATION = (
    "numpy.random.SeedSequence(seed, spawn_key=(city_key, block_x, block_y)) with "
    "city_key = first 4 bytes (little-endian) of sha256(city_id); one stream per block"
)

CONVENTIONS: dict[str, Any] = {
    "pixel_coordinates": "continuous image coordinates: x right, y down, pixel corners on "
    "integers, pixel (col, row) centred at (col+0.5, row+0.5)",
    "tile": "tile (row r, col c) covers x in [T*c, T*c+T), y in [T*r, T*r+T)",
    "block": "2x2 adjacent tiles; block_x counts along x, block_y along y; centre = the corner "
    "the four tiles share",
    "p_slot_order": ["top-left", "top-right", "bottom-left", "bottom-right"],
    "p_slot_offsets": [list(o) for o in P_SLOT_OFFSETS],
    "p_slot_frame": "image frame (x right, y down), units of tile_size/2 from the block centre",
    "norm_unit": "x_norm = (u - cx) / (tile_size/2), y_norm = (v - cy) / (tile_size/2), image "
    "frame; x_uccs = x_norm, y_uccs = -y_norm (y up); norm_unit_px per city in cities/*/city.json",
    "heading": "heading_deg = compass bearing of the view's up direction, clockwise from grid "
    "north (image up), [0, 360)",
    "theta": "theta = (360 - heading_deg) % 360 in degrees (counter-clockwise from north); "
    "x_cosa = cos(theta), y_sina = sin(theta)",
    "true_heading": "true_heading_deg = (heading_deg + meridian_convergence_deg) % 360, the "
    "convergence being the true azimuth of grid north at the pose",
    "satellite_patch": "patch whose up points along heading_deg, centred on the sub-pixel pose, "
    "bilinear, only the patch warped",
    "paths": "relative to the dataset root, POSIX separators",
}


def read_manifest(root: Path) -> dict[str, Any]:
    """The dataset's manifest, or an empty one when the dataset has none yet."""
    path = root / layout.MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(
            f"manifest '{path}' is unreadable or not valid JSON ({exc})",
            "rebuild the dataset or restore manifest.json",
        ) from exc
    if not isinstance(data, dict):
        raise DatasetError(f"manifest '{path}' is not a JSON object", "rebuild the dataset")
    return data


def _merge(old: Any, new: Any) -> Any:
    """``new`` over ``old``, recursively for mappings (so per-city entries keep earlier keys)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = dict(old)
        for k, v in new.items():
            out[k] = _merge(old.get(k), v)
        return out
    return new


def update_manifest(
    stage: Stage, sections: dict[str, Any], *, drop: frozenset[str] = frozenset()
) -> None:
    """Stage a manifest: previous content, ``sections`` merged in (``drop`` removed), file list
    brought up to date.

    Files under folders the stage replaces are dropped from the list; staged files are added
    with their size and hash; the manifest itself is not listed.
    """
    stage.flush()
    staged_manifest = stage.path / layout.MANIFEST
    old = (
        json.loads(staged_manifest.read_text())
        if staged_manifest.is_file()
        else read_manifest(stage.root)
    )
    files: dict[str, Any] = dict(old.get("files", {}))
    for rel in list(files):
        if any(rel == d or rel.startswith(d + "/") for d in stage.replace_dirs):
            del files[rel]
    for rec in stage.records.values():
        if rec.path != layout.MANIFEST:
            files[rec.path] = {"size": rec.size, "sha256": rec.sha256}
    manifest: dict[str, Any] = {
        "format": "bearing-data",
        "format_version": "1.0",
        "package_version": __version__,
        "software": provenance.software_versions(),
    }
    for key, value in old.items():
        if key not in ("files", "format", "format_version", "package_version", "software", *drop):
            manifest[key] = value
    for key, value in sections.items():
        manifest[key] = _merge(manifest.get(key), value)
    manifest["conventions"] = CONVENTIONS
    manifest["files"] = {rel: files[rel] for rel in sorted(files)}  # keys only: 2x faster
    stage.write_json(layout.MANIFEST, manifest)
