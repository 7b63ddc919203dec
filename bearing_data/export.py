"""Export to the reference layout read by the Bearing-UAV authors' code (CONVENTIONS 5 and 10).

For each city a folder ``sat_{res}_{city}_b{blocks}_s{per_block}`` holds the tiles (``rst/``),
the satellite-view patches with their JSON (``patches/``) and ``metadata/metadata.csv``; with
several cities a merged ``c{n}m_{res}_{ids}_b{blocks}_s{per_block}/metadata/metadata.csv``
lists them all. The reference loader opens paths with ``cv2.imread`` as written, so paths are
absolute by default, or relative to the export root (run the reference code from there).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError, OutputPathError
from bearing_data.metadata import REFERENCE_COLUMNS, read_table, table_to_csv
from bearing_data.output import staged
from bearing_data.reference import resolution_tag
from bearing_data.tiling import read_city_record

__all__ = ["ExportReport", "export_reference", "reference_set_name"]


@dataclass(frozen=True)
class ExportReport:
    root: Path
    sets: tuple[str, ...]
    samples: int
    files: int


def reference_set_name(view: str, res_tag: str, city_id: str, n_blocks: int, per_block: int) -> str:
    """e.g. ``sat_254k_37bc_b15_s100``."""
    return f"{view}_{res_tag}_{city_id}_b{n_blocks}_s{per_block}"


def _place(src: Path, dest: Path) -> None:
    """Hard-link (same file system) or copy a file into the export."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dest)
    except OSError:
        shutil.copyfile(src, dest)


def export_reference(
    dataset: Path, out: Path, *, paths: Literal["absolute", "relative"] = "absolute"
) -> ExportReport:
    """Write the reference folders and metadata for every city of a built dataset."""
    meta = read_table(dataset / layout.METADATA)
    if meta.empty:
        raise DatasetError(f"'{dataset}' has no samples", "run 'bearing-data sample' first")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise OutputPathError(
            f"export folder '{out}' exists and is not empty", "choose a new folder"
        )
    if out.resolve().is_relative_to(dataset.resolve()):
        raise OutputPathError(
            f"export folder '{out}' is inside the dataset", "export next to the dataset instead"
        )
    root = out.resolve()
    frames: list[pd.DataFrame] = []
    sets: list[str] = []
    n_files = 0
    res_tags: set[str] = set()
    blocks_per_side: list[int] = []
    per_blocks: list[int] = []
    with staged(out) as stage:
        for cid, rows in meta.groupby("city_id", sort=True):
            record = read_city_record(dataset, str(cid))
            tag = resolution_tag(float(record["gsd_m"]), max(record["width"], record["height"]))
            res_tags.add(tag)
            n_blocks = int(record["grid"]["n_blocks_x"])
            per_block = int(rows.groupby(["block_x", "block_y"]).size().max())
            blocks_per_side.append(n_blocks)
            per_blocks.append(per_block)
            name = reference_set_name("sat", tag, str(cid), n_blocks, per_block)
            sets.append(name)
            mapping: dict[str, str] = {}
            for col in ("p1_path", "p2_path", "p3_path", "p4_path"):
                for rel in rows[col].unique():
                    mapping.setdefault(rel, f"{name}/rst/{Path(rel).name}")
            for rel in rows["sat_path"]:
                mapping[rel] = f"{name}/patches/{Path(rel).name}"
            for rel in rows["json_path"]:
                mapping[rel] = f"{name}/patches/{Path(rel).name}"
            for src_rel, dest_rel in mapping.items():
                _place(dataset / src_rel, stage.file(dest_rel))
            n_files += len(mapping)

            final = {
                src: str(root / dest) if paths == "absolute" else dest
                for src, dest in mapping.items()
            }
            ref = rows.copy()
            for col in ("p1_path", "p2_path", "p3_path", "p4_path"):
                ref[col] = ref[col].map(final)
            ref["target_path"] = ref["sat_path"].map(final)
            ref = ref[list(REFERENCE_COLUMNS)].reset_index(drop=True)
            stage.write_text(f"{name}/metadata/metadata.csv", table_to_csv(ref))
            frames.append(ref)
        if len(frames) > 1:
            merged_name = reference_set_name(
                f"c{len(frames)}m",
                "-".join(sorted(res_tags)),
                "all",
                max(blocks_per_side),
                max(per_blocks),
            )
            stage.write_text(
                f"{merged_name}/metadata/metadata.csv",
                table_to_csv(pd.concat(frames, ignore_index=True)),
            )
            sets.append(merged_name)
        where = " (relative to this folder: run the reference code from here)" * (
            paths == "relative"
        )
        stage.write_text(
            "EXPORT.txt",
            f"Reference-layout export written by bearing-data.\n"
            f"Paths in metadata/metadata.csv are {paths}{where}.\n",
        )
    return ExportReport(out, tuple(sets), len(meta), n_files)
