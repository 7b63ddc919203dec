"""``split_dataset``: label a dataset's samples and write the split files, report and manifest."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError
from bearing_data.io.manifest import read_manifest, update_manifest
from bearing_data.io.staging import staged
from bearing_data.io.tables import table_to_csv
from bearing_data.seeds import split_rng
from bearing_data.splits.assign import assign_blocks, assign_cities, assign_random, assign_regions
from bearing_data.splits.leakage import LEAKAGE_DEFINITIONS, leakage_report
from bearing_data.splits.options import (
    DEFAULT_CELL,
    SEED_DERIVATION,
    SPLIT_VALUES,
    Ratios,
    check_options,
    required_buffer,
)
from bearing_data.splits.poses import pose_table

__all__ = ["SplitReport", "split_dataset"]


@dataclass
class SplitReport:
    """What :func:`split_dataset` did."""

    root: Path
    strategy: str
    seed: int
    ratios: Ratios | None
    cell: int | None
    buffer: int | None
    buffer_required: int | None
    test_city: str | None
    val_city: str | None
    counts: dict[str, int]
    blocks: dict[str, int]
    leakage: dict[str, dict[str, Any]]
    val_test_buffer: bool | None = None
    seconds: float = 0.0

    @property
    def cost(self) -> dict[str, Any]:
        """What a leak-free split cost: the samples in no split (region buffers), count and
        share of all samples."""
        total = sum(self.counts.values())
        excluded = self.counts.get("excluded", 0)
        return {
            "samples": total,
            "excluded": excluded,
            "excluded_share": excluded / total if total else 0.0,
        }

    def section(self) -> dict[str, Any]:
        """The manifest's ``split`` section."""
        return {
            "strategy": self.strategy,
            "seed": self.seed,
            "seed_derivation": SEED_DERIVATION,
            "ratios": None if self.ratios is None else list(self.ratios),
            "cell": self.cell,
            "buffer": self.buffer,
            "buffer_required": self.buffer_required,
            "val_test_buffer": self.val_test_buffer,
            "test_city": self.test_city,
            "val_city": self.val_city,
            "column": layout.SPLIT_COLUMN,
            "values": list(SPLIT_VALUES),
            "counts": self.counts,
            "blocks": self.blocks,
            "leakage": self.leakage,
            "cost": self.cost,
        }

    def buffer_note(self) -> str | None:
        """A warning when a region split's buffer is below the one its grid needs."""
        need = self.buffer_required
        if self.buffer is None or need is None or self.buffer >= need:
            return None
        return (
            f"--buffer {self.buffer} is below {need}, the smallest that rules out "
            "footprint overlap and shared tiles with train on this grid"
        )


def _dataset_buffer(manifest: dict[str, Any], poses: pd.DataFrame) -> int:
    grid = manifest.get("recipe", {}).get("grid", {})
    return required_buffer(
        int(grid.get("tile_size", 256)),
        int(grid.get("stride_tiles", 1)),
        grid.get("sampling_half"),
        float(poses["patch_size"].max()),
    )


def _read_samples(root: Path, seed: int | None) -> tuple[dict[str, Any], int, pd.DataFrame]:
    """The manifest, the seed (the given one or the manifest's root seed) and metadata.csv as
    text, without a previous split column."""
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "build one with bearing-data build",
        )
    manifest = read_manifest(root)
    if seed is None:
        seed = manifest.get("seeds", {}).get("root_seed", manifest.get("recipe", {}).get("seed"))
        if not isinstance(seed, int):
            raise DatasetError("the manifest records no root seed", "pass --seed")
    path = root / layout.METADATA
    if not path.is_file():
        raise DatasetError(f"'{path}' is missing", "sample the dataset first (bearing-data build)")
    raw = pd.read_csv(path, dtype=str, keep_default_na=False)
    if not len(raw):
        raise DatasetError(f"'{path}' has no samples", "sample the dataset first")
    return manifest, seed, raw.drop(columns=[layout.SPLIT_COLUMN], errors="ignore")


def _write(root: Path, raw: pd.DataFrame, report: SplitReport) -> None:
    """Stage metadata.csv with its split column, the split tables, the leakage report and the
    manifest's ``split`` section."""
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(raw))
        stage.replace_dir(layout.SPLITS_DIR)
        for name in layout.SPLITS:
            rows = raw[raw[layout.SPLIT_COLUMN] == name]
            stage.write_text(layout.split_table(name), table_to_csv(rows))
        section = report.section()
        stage.write_json(
            layout.LEAKAGE_JSON,
            {
                "strategy": report.strategy,
                "seed": report.seed,
                "counts": report.counts,
                "leakage": report.leakage,
                "cost": report.cost,
                "val_test_buffer": report.val_test_buffer,
                "definitions": LEAKAGE_DEFINITIONS,
            },
        )
        update_manifest(stage, {"split": section})


def split_dataset(
    root: Path,
    *,
    strategy: str = "random",
    ratios: Sequence[float] | str | None = None,
    seed: int | None = None,
    cell: int | None = None,
    buffer: int | None = None,
    test_city: str | None = None,
    val_city: str | None = None,
    val_test_buffer: bool | None = None,
) -> SplitReport:
    """Split a dataset's samples and write the ``split`` column, ``splits/`` and the manifest.

    ``seed`` defaults to the manifest's root seed; ``ratios`` (three shares, or their text
    ``"0.7,0.2,0.1"``) to 0.7, 0.2, 0.1; ``cell`` (region only) to 2 blocks; ``buffer``
    (region only) to :func:`required_buffer` of the dataset's grid; ``val_test_buffer``
    (region only, default True) keeps the buffer between val and test too, so every pair of
    splits is leak-free (False: only between train and the held-out splits, as before).
    Re-running replaces the previous split.
    """
    t0 = time.perf_counter()
    r = check_options(
        strategy,
        ratios,
        seed=seed,
        cell=cell,
        buffer=buffer,
        test_city=test_city,
        val_city=val_city,
        val_test_buffer=val_test_buffer,
    )
    manifest, seed, raw = _read_samples(root, seed)
    poses = pose_table(raw)
    rng = split_rng(seed, strategy)
    need = None
    if strategy == "random":
        labels = assign_random(poses, r, rng)
    elif strategy == "block":
        labels = assign_blocks(poses, r, rng)
    elif strategy == "region":
        need = _dataset_buffer(manifest, poses)
        cell = DEFAULT_CELL if cell is None else cell
        buffer = need if buffer is None else buffer
        val_test_buffer = True if val_test_buffer is None else val_test_buffer
        labels = assign_regions(poses, r, rng, cell, buffer, val_test_buffer)
    else:
        assert test_city is not None
        labels = assign_cities(poses, r, rng, test_city, val_city)
    raw[layout.SPLIT_COLUMN] = labels.to_numpy()
    blocks = poses.assign(split=labels).drop_duplicates(["city_id", "block_x", "block_y", "split"])
    report = SplitReport(
        root=root,
        strategy=strategy,
        seed=seed,
        ratios=None if strategy == "city" and val_city is not None else r,
        cell=cell,
        buffer=buffer,
        buffer_required=need,
        test_city=test_city,
        val_city=val_city,
        counts={k: int((labels == k).sum()) for k in SPLIT_VALUES},
        blocks={k: int((blocks["split"] == k).sum()) for k in SPLIT_VALUES},
        leakage=leakage_report(poses, labels),
        val_test_buffer=val_test_buffer,
    )
    _write(root, raw, report)
    report.seconds = time.perf_counter() - t0
    return report
