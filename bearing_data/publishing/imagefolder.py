"""The ``imagefolder`` format, for small datasets: the image files and a ``metadata.csv`` per
config and split (``{config}/{split}/metadata.csv``).

``file_name`` is the query and ``p1_file_name`` .. ``p4_file_name`` the tiles, so
``load_dataset`` gives five image columns. The tiles a split uses are copied into that split's
folder (ImageFolder resolves file names inside the metadata file's folder only). Each
config/split is one work unit.
"""

from __future__ import annotations

from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from bearing_data.errors import ParameterError
from bearing_data.io.codecs import FileRecord, write_atomic
from bearing_data.io.staging import Stage, relkey, safe_relpath
from bearing_data.io.tables import table_to_csv
from bearing_data.parallel import Executor
from bearing_data.progress import Progress
from bearing_data.publishing.source import (
    SAMPLE_JSON,
    TILE_SLOTS,
    Column,
    Part,
    Source,
    file_size,
    map_units,
    read_file,
    split_rows,
    tile_id,
)

__all__ = ["MAX_IMAGEFOLDER_FILES", "stage_imagefolder"]

#: ImageFolder stages one file per image; above this, Parquet is the only sensible format.
MAX_IMAGEFOLDER_FILES = 50_000


@dataclass(frozen=True)
class _FolderTask:
    """One work unit of the imagefolder format: one config/split's folder (its images and
    its metadata.csv), written into the stage by itself (picklable: paths are absolute)."""

    root: Path  # the dataset
    stage: Path  # the stage folder
    folder: str  # {config}/{split}
    files: tuple[str, ...]  # dataset-relative images to copy, in order of first use
    table: pd.DataFrame  # metadata.csv without its last column, sample_json
    json_paths: tuple[str, ...]


def _put(stage: Path, rel: str, data: bytes, made: set[str]) -> FileRecord:
    """Write a stage file (temporary name, then renamed), making its folders below the stage
    but never the stage itself (unlike ``output.stage_file``): a stage removed after a
    failure stays removed."""
    key = relkey(rel)
    folder = key.rpartition("/")[0]
    if folder and folder not in made:
        p = stage
        for name in folder.split("/"):
            p = p / name
            with suppress(FileExistsError):
                p.mkdir()
        made.add(folder)
    write_atomic(stage / key, data)
    return FileRecord.of(key, data)


def _write_folder(task: _FolderTask) -> tuple[FileRecord, ...]:
    """Copy a split's images and write its metadata.csv (a work unit)."""
    made: set[str] = set()
    records = [
        _put(task.stage, f"{task.folder}/{safe_relpath(rel)}", read_file(task.root, rel), made)
        for rel in task.files
    ]
    table = task.table.copy()
    table[SAMPLE_JSON.name] = [
        read_file(task.root, p).decode("utf-8").rstrip("\n") for p in task.json_paths
    ]
    text = table_to_csv(table)
    records.append(_put(task.stage, f"{task.folder}/metadata.csv", text.encode("utf-8"), made))
    return tuple(records)


def _columns(src: Source, dropped: list[str]) -> list[Column]:
    """The columns ``load_dataset`` gives for every config (the card lists them)."""
    return [
        Column("image", "image", "Query image (file_name)."),
        *(Column(s, "image", f"Tile {s} ({s}_file_name).") for s in TILE_SLOTS),
        Column("sample_id", "string", "Sample id."),
        *(Column(f"{s}_tile", "string", f"Tile id of slot {s}.") for s in TILE_SLOTS),
        *(c for c in src.label_columns if c.name not in dropped),
        SAMPLE_JSON,
    ]


def stage_imagefolder(
    stage: Stage, src: Source, ex: Executor, progress: Progress
) -> tuple[list[Part], dict[str, list[Column]], list[str]]:
    """Copy the images of every config/split and write their metadata.csv files, one work
    unit per config/split on ``ex``: the parts, each config's columns, and the label columns
    left out because a split has them empty (ImageFolder infers types per split)."""
    plan: list[tuple[str, str, pd.DataFrame, str]] = []
    files = 0
    for config, query_col in src.views.items():
        for split, rows in split_rows(src, query_col).items():
            meta = src.meta.iloc[rows]
            distinct = set(meta[query_col])
            for slot in TILE_SLOTS:
                distinct.update(meta[f"{slot}_path"])
            files += len(distinct) + 1
            plan.append((config, split, meta, query_col))
    if files > MAX_IMAGEFOLDER_FILES:
        raise ParameterError(
            f"--format imagefolder would stage {files:,} files (more than "
            f"{MAX_IMAGEFOLDER_FILES:,}; the Hub allows 100,000 per repository)",
            "use --format parquet, which packs the images into a few Parquet shards",
        )
    label_names = [c.name for c in src.label_columns]
    dropped = sorted(
        {name for _, _, meta, _ in plan for name in label_names if (meta[name] == "").all()}
    )
    stage_path, root = stage.path.resolve(), src.root.resolve()
    tasks: list[_FolderTask] = []
    for config, split, meta, query_col in plan:
        copies = dict.fromkeys(
            [*meta[query_col], *(p for s in TILE_SLOTS for p in meta[f"{s}_path"])]
        )
        for rel in copies:
            file_size(src.root, rel)  # a missing file fails here, before any is written
        table = pd.DataFrame({"file_name": meta[query_col].to_numpy()})
        for slot in TILE_SLOTS:
            table[f"{slot}_file_name"] = meta[f"{slot}_path"].to_numpy()
        table["sample_id"] = meta["sample_id"].to_numpy()
        for slot in TILE_SLOTS:
            table[f"{slot}_tile"] = [tile_id(src, p) for p in meta[f"{slot}_path"]]
        for name in label_names:
            if name not in dropped:
                table[name] = meta[name].to_numpy()
        json_paths = tuple(meta["json_path"])
        tasks.append(
            _FolderTask(root, stage_path, f"{config}/{split}", tuple(copies), table, json_paths)
        )
    progress.start("imagefolder", sum(len(t.table) for t in tasks))

    def done(i: int, records: tuple[FileRecord, ...]) -> None:
        stage.add_records(records)
        progress.advance(len(tasks[i].table))

    map_units(ex, _write_folder, tasks, done)
    parts: list[Part] = []
    for (config, split, meta, _), task in zip(plan, tasks, strict=True):
        listed = sorted(f"{task.folder}/{safe_relpath(r)}" for r in task.files)
        parts.append(Part(config, split, len(meta), (f"{task.folder}/metadata.csv", *listed)))
    return parts, dict.fromkeys(src.views, _columns(src, dropped)), dropped
