"""``croissant.json`` of the staged Hub folder (Parquet): every staged file with sha256, a
FileSet of shards per config, and a record set per config (satellite-view, uav-view, ...,
tiles) whose fields are the shards' columns, typed, with the split taken from the shard name.

Built with the shared builders of :mod:`bearing_data.metadata.croissant`; mlcroissant is the
``metadata`` extra (also part of ``publish``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bearing_data.io.codecs import hash_file, json_bytes
from bearing_data.metadata.croissant import (
    build_metadata,
    check_croissant,
    cities_record_set,
    cr_field,
    encoding_format,
    splits_record_set,
)
from bearing_data.metadata.describe import import_optional, load_info
from bearing_data.publishing.source import HUB_SPLITS, TILES_CONFIG, Column, Part

__all__ = ["CROISSANT_FILE", "hub_croissant"]

CROISSANT_FILE = "croissant.json"
#: The split of a shard from its path (``data/{config}/{split}-NNNNN-of-NNNNN.parquet``);
#: mlcroissant applies it to the path and again to the split it found, so both match.
_SPLIT_RE = r"^(?:.*/)?(train|validation|test)(?:-[0-9]+-of-[0-9]+\.parquet)?$"


def _config_record_set(mlc: Any, config: str, columns: Sequence[Column], has_split: bool) -> Any:
    file_set = f"{config}-parquet"
    src = mlc.Source
    fields = []
    for col in columns:
        transforms = [mlc.Transform(json_path="bytes")] if col.kind == "image" else []
        source = src(file_set=file_set, extract=mlc.Extract(column=col.name), transforms=transforms)
        fields.append(cr_field(mlc, config, col.name, col.kind, source, col.description))
    if has_split:
        split_src = src(
            file_set=file_set,
            extract=mlc.Extract(file_property="fullpath"),
            transforms=[mlc.Transform(regex=_SPLIT_RE)],
        )
        fields.append(
            cr_field(
                mlc,
                config,
                "split",
                "string",
                split_src,
                "The Hub split (from the shard's file name).",
                "splits/name",
            )
        )
    key = "tile_id" if config == TILES_CONFIG else "sample_id"
    return mlc.RecordSet(
        id=config,
        name=config,
        description=f"The {config} config: one row per {key.split('_')[0]}.",
        key=f"{config}/{key}",
        fields=fields,
    )


def hub_croissant(
    root: Path,
    folder: Path,
    parts: Sequence[Part],
    columns: Mapping[str, Sequence[Column]],
    *,
    license: str,
    url: str,
) -> bytes:
    """The validated Croissant document of the Hub folder ``folder`` staged from ``root``."""
    mlc = import_optional("mlcroissant")
    info = load_info(root)
    staged = sorted({f for p in parts for f in p.files} | {"README.md"})
    distribution: list[Any] = [
        mlc.FileObject(
            id=rel,
            name=rel,
            content_url=rel,
            content_size=f"{(folder / rel).stat().st_size} B",
            encoding_formats=[encoding_format(rel)],
            sha256=hash_file(folder / rel),
        )
        for rel in staged
    ]
    record_sets = [splits_record_set(mlc, HUB_SPLITS), cities_record_set(mlc, info)]
    for config in dict.fromkeys(p.config for p in parts):
        distribution.append(
            mlc.FileSet(
                id=f"{config}-parquet",
                name=f"{config}-parquet",
                includes=[f"data/{config}/*.parquet"],
                encoding_formats=["application/x-parquet"],
            )
        )
        record_sets.append(_config_record_set(mlc, config, columns[config], config != TILES_CONFIG))
    metadata = build_metadata(
        mlc, info, license=license, distribution=distribution, record_sets=record_sets, url=url
    )
    doc: dict[str, Any] = metadata.to_json()
    check_croissant(doc)
    return json_bytes(doc, indent=True)
