"""Export to the reference layout read by the Bearing-UAV authors' code (CONVENTIONS 5 and 10).

For each city a folder ``sat_{res}_{city}_b{blocks}_s{per_block}`` holds the tiles (``rst/``),
the satellite-view patches with their JSON (``patches/``) and ``metadata/metadata.csv``; with
several cities a merged ``c{n}m_{res}_{ids}_b{blocks}_s{per_block}/metadata/metadata.csv``
lists them all. The reference loader opens paths with ``cv2.imread`` as written, so paths are
absolute by default, or relative to the export root (run the reference code from there).
With ``view="uav"`` each city also gets ``uav_{res}_{city}_b{blocks}_s{K}`` (UVPs + sample JSON)
and a merged ``..._v3d`` set (the UAV cross-view set) whose target_path points at the UVPs.
With ``view="query"`` the ``sat_...`` sets hold, in ``patches/``, the samples' query-epoch
patches (``query_path``, cut from the city's second image) instead of the satellite view, and
their target_path points at them: the reference model is trained or tested on another date
against the same tiles. Samples of cities without a query image are left out.

``{res}`` is the reference's tag (``124k``, ``254k``, ``504k``, ``1m4k``) for its resolutions
0.125 / 0.25 / 0.5 / 1 m/px at 4096 px or at the pyramid sizes 8192 / 4096 / 2048 / 1024 px, else
made of the resolution and size (``sources.reference.resolution_tag``). After the reference
columns come the optional ``pyr, alt, alt_norm, fov`` the reference loader reads (else it falls
back to 1, 200 m, 1.0, 64 m for every level): ``pyr`` 1 / 2 / 4 / 8 for those resolutions (else
gsd / 0.125 m), ``alt`` = 102.2628 m x pyr (the level's camera altitude), ``fov`` = the patch's
ground width at the level (32 / 64 / 128 / 256 m for 256 px), and ``alt_norm`` = the sample's
camera height (the recipe's camera, or UAV camera for the ``uav`` sets) over ``alt``: 1.0 when
the camera flies at the level's altitude, as the loader's defaults assume.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from bearing_data import layout
from bearing_data.dataset import dataset_files, dataset_recipe, read_city_record
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.io.staging import Stage, staged
from bearing_data.io.tables import (
    REFERENCE_COLUMNS,
    REFERENCE_PYRAMID_COLUMNS,
    read_table,
    table_to_csv,
)
from bearing_data.recipes import UavSpec
from bearing_data.sources.reference import pyramid_columns, resolution_tag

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


def _with_pyramid(
    ref: pd.DataFrame, rows: pd.DataFrame, height_for: Callable[[float], float]
) -> pd.DataFrame:
    """The reference columns plus ``pyr, alt, alt_norm, fov`` of each row (camera height of a
    patch ``patch_size * gsd_m`` wide from ``height_for``)."""
    cols = [
        pyramid_columns(float(g), int(n), height_for(float(n) * float(g)))
        for g, n in zip(rows["gsd_m"], rows["patch_size"], strict=True)
    ]
    out = ref[list(REFERENCE_COLUMNS)].reset_index(drop=True)
    extra = pd.DataFrame(cols, columns=list(REFERENCE_PYRAMID_COLUMNS))
    return pd.concat([out, extra], axis=1)


def _uav_set(
    dataset: Path, stage: Stage, rows: pd.DataFrame, name: str, final: dict[str, str],
    resolve: Callable[[str], str], height_for: Callable[[float], float],
) -> tuple[pd.DataFrame, int]:  # fmt: skip
    """Stage a city's ``uav_...`` set (UVPs + sample JSON in ``patches/``, metadata whose
    target_path is the UVP and whose p1..p4 are the sat set's tiles); return its table."""
    rows = rows[rows["uav_path"].fillna("").astype(str) != ""]
    for col in ("uav_path", "json_path"):
        for rel in rows[col]:
            _place(dataset / rel, stage.file(f"{name}/patches/{Path(rel).name}"))
    ref = rows.copy()
    for col in ("p1_path", "p2_path", "p3_path", "p4_path"):
        ref[col] = ref[col].map(final)
    ref["target_path"] = [resolve(f"{name}/patches/{Path(r).name}") for r in rows["uav_path"]]
    ref = _with_pyramid(ref, rows, height_for)
    stage.write_text(f"{name}/metadata/metadata.csv", table_to_csv(ref))
    return ref, 2 * len(rows)


def _check_sources(dataset: Path, meta: pd.DataFrame, view: str) -> None:
    """Refuse, before the export folder exists, a file to copy that leaves the dataset root."""
    columns = ["p1_path", "p2_path", "p3_path", "p4_path", "json_path"]
    columns.append("query_path" if view == "query" else "sat_path")
    if view == "uav":
        columns.append("uav_path")
    rels = (str(p) for c in columns for p in meta[c].fillna("").unique() if str(p))
    dataset_files(dataset, rels)


def _with_query(dataset: Path, meta: pd.DataFrame) -> pd.DataFrame:
    """The rows that have a query-epoch patch (``view="query"``), refusing a dataset without."""
    has = (
        meta["query_path"].fillna("").astype(str) != ""
        if "query_path" in meta.columns
        else pd.Series(False, index=meta.index)
    )
    if not has.any():
        raise DatasetError(
            f"'{dataset}' has no query-epoch patches (empty query_path)",
            "give the city a second image with the recipe key 'query: {image: PATH}' and rebuild",
        )
    return meta[has]


def export_reference(
    dataset: Path,
    out: Path,
    *,
    paths: str = "absolute",
    view: str = "sat",
) -> ExportReport:
    """Write the reference folders and metadata for every city of a built dataset.

    ``view="uav"`` adds, per city, ``uav_{res}_{city}_b{N}_s{K}`` (UVPs and sample JSON, K the
    most UVPs of a block) and the merged ``..._v3d`` set whose target_path points at the UVPs.
    """
    if paths not in ("absolute", "relative"):
        raise ParameterError(f"--paths is '{paths}'", "use 'absolute' or 'relative'")
    if view not in ("sat", "uav", "query"):
        raise ParameterError(f"--view is '{view}'", "use 'sat', 'uav' or 'query'")
    meta = read_table(dataset / layout.METADATA)
    if meta.empty:
        raise DatasetError(f"'{dataset}' has no samples", "run 'bearing-data sample' first")
    if view == "query":
        meta = _with_query(dataset, meta)
    if view == "uav" and (
        "uav_path" not in meta.columns or not (meta["uav_path"].fillna("") != "").any()
    ):
        raise DatasetError(
            f"'{dataset}' has no UAV views", "run 'bearing-data render DATASET --view uav' first"
        )
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise OutputPathError(
            f"export folder '{out}' exists and is not empty", "choose a new folder"
        )
    if out.resolve().is_relative_to(dataset.resolve()):
        raise OutputPathError(
            f"export folder '{out}' is inside the dataset", "export next to the dataset instead"
        )
    _check_sources(dataset, meta, view)
    root = out.resolve()
    recipe = dataset_recipe(dataset)
    frames: list[pd.DataFrame] = []
    sets: list[str] = []
    n_files = 0
    res_tags: set[str] = set()
    blocks_per_side: list[int] = []
    per_blocks: list[int] = []
    uav_frames: list[pd.DataFrame] = []
    uav_per_blocks: list[int] = []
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
            patch_col = "query_path" if view == "query" else "sat_path"
            for rel in rows[patch_col]:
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
            ref["target_path"] = ref[patch_col].map(final)
            ref = _with_pyramid(ref, rows, recipe.camera.height_for)
            stage.write_text(f"{name}/metadata/metadata.csv", table_to_csv(ref))
            frames.append(ref)
            with_uav = rows.iloc[:0]
            if view == "uav":
                with_uav = rows[rows["uav_path"].fillna("").astype(str) != ""]
            if not with_uav.empty:
                k = int(with_uav.groupby(["block_x", "block_y"]).size().max())
                uav_name = reference_set_name("uav", tag, str(cid), n_blocks, k)
                frame, n = _uav_set(
                    dataset, stage, rows, uav_name, final,
                    lambda d: str(root / d) if paths == "absolute" else d,
                    (recipe.uav or UavSpec()).height_for,
                )  # fmt: skip
                sets.append(uav_name)
                uav_frames.append(frame)
                uav_per_blocks.append(k)
                n_files += n
        if uav_frames:
            v3d = reference_set_name(
                f"c{len(uav_frames)}m", "-".join(sorted(res_tags)), "all",
                max(blocks_per_side), max(uav_per_blocks),
            ) + "_v3d"  # fmt: skip
            stage.write_text(
                f"{v3d}/metadata/metadata.csv",
                table_to_csv(pd.concat(uav_frames, ignore_index=True)),
            )
            sets.append(v3d)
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
        query_note = (
            "The patches (target_path) are the query epoch's (query_path), not the "
            "satellite view.\n" if view == "query" else ""
        )  # fmt: skip
        stage.write_text(
            "EXPORT.txt",
            f"Reference-layout export written by bearing-data.\n"
            f"Paths in metadata/metadata.csv are {paths}{where}.\n{query_note}",
        )
    return ExportReport(out, tuple(sets), len(meta), n_files)
