"""The parquet format: every config and split loads back with the real ``datasets`` library,
the tiles config matches tiles.csv, shards and row groups stay within their limits, tiles can
be embedded, and an unreadable image fails one work unit with nothing left behind."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bearing_data import layout
from bearing_data.errors import DatasetError
from bearing_data.parallel import Scheduler
from bearing_data.publishing import (
    STAGING_MARKER,
    PublishOptions,
    PublishReport,
    parquet,
    stage_hub_folder,
)

from .conftest import REPO_ID, expected_rows, front_matter, load, read_bgr, stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


FLOAT_COLS = ("u", "v", "lon", "lat", "heading_deg", "true_heading_deg", "theta", "x_norm",
              "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina", "iou_p1", "iou_p2", "iou_p3",
              "iou_p4", "outside_fraction", "nodata_fraction", "gsd_m")  # fmt: skip
INT_COLS = ("block_x", "block_y", "sample_index", "patch_size")


@pytest.mark.parametrize("config", ["satellite-view", "uav-view"])
def test_every_split_loads_back_with_datasets(
    dataset: Path,
    source: pd.DataFrame,
    hub_small_shards: tuple[Path, PublishReport],
    tmp_path: Path,
    config: str,
) -> None:
    out, _ = hub_small_shards
    ds = load(out, config, tmp_path / "cache")
    assert set(ds) == {"train", "validation", "test"}
    tiles = load(out, "tiles", tmp_path / "cache")["train"]
    tile_ids = set(tiles["tile_id"])
    for split, part in ds.items():
        want = expected_rows(source, config, split)
        assert part.num_rows == len(want) > 0
        assert isinstance(part.features["image"], datasets.Image)
        query_col = "uav_path" if config == "uav-view" else "sat_path"
        for i, row in enumerate(part):
            src = want.iloc[i]
            assert row["sample_id"] == src["sample_id"]
            on_disk = read_bgr(dataset / src[query_col])
            assert on_disk.shape[:2] == (int(src["patch_size"]),) * 2
            assert row["image"].size == on_disk.shape[1::-1]
            decoded = np.asarray(row["image"].convert("RGB"))[..., ::-1]
            assert np.array_equal(decoded, on_disk)
            for col in FLOAT_COLS:
                assert row[col] == float(src[col]), col
            for col in INT_COLS:
                assert row[col] == int(src[col]), col
            assert row["city_id"] == src["city_id"]
            for slot in ("p1", "p2", "p3", "p4"):
                assert row[f"{slot}_tile"] == Path(src[f"{slot}_path"]).stem
                assert row[f"{slot}_tile"] in tile_ids
            doc = (dataset / src["json_path"]).read_text().rstrip("\n")
            assert row["sample_json"] == doc
            assert json.loads(row["sample_json"])["sample_id"] == src["sample_id"]
        assert "split" not in part.column_names
        assert not any(c.endswith("_path") for c in part.column_names)


def test_tiles_config_matches_tiles_csv(
    dataset: Path, hub_small_shards: tuple[Path, PublishReport], tmp_path: Path
) -> None:
    out, _ = hub_small_shards
    ds = load(out, "tiles", tmp_path / "cache")
    assert list(ds) == ["train"]
    tiles = pd.read_csv(dataset / layout.TILES_TABLE, dtype=str, keep_default_na=False)
    part = ds["train"]
    assert part.num_rows == len(tiles)
    for row, (_, src) in zip(part, tiles.iterrows(), strict=True):
        assert row["tile_id"] == src["tile_id"]
        width, height = int(src["x1"]) - int(src["x0"]), int(src["y1"]) - int(src["y0"])
        assert row["image"].size == (width, height)
        assert row["center_lon"] == float(src["center_lon"])
        assert set(filter(None, row["used_by"].split(","))) <= {"train", "validation", "test"}
    assert any(row["used_by"] for row in part)


def test_shards_and_row_groups(hub_a: Path, hub_small_shards: tuple[Path, PublishReport]) -> None:
    out, report = hub_small_shards
    train = sorted((out / "data" / "satellite-view").glob("train-*.parquet"))
    assert len(train) > 1
    n = len(train)
    assert [p.name for p in train] == [f"train-{i:05d}-of-{n:05d}.parquet" for i in range(n)]
    for path in out.rglob("*.parquet"):
        assert path.stat().st_size <= 500_000, path
        meta = pq.ParquetFile(path).metadata
        assert all(meta.row_group(i).num_rows <= 10 for i in range(meta.num_row_groups))
    assert report.file_count == len(list(out.rglob("*.parquet"))) + 2  # + README, croissant
    assert report.total_bytes == sum(
        p.stat().st_size for p in out.rglob("*") if p.is_file() and p.name != STAGING_MARKER
    )
    # default options: one shard per split here, 100-row groups
    for path in (hub_a / "data").rglob("*.parquet"):
        meta = pq.ParquetFile(path).metadata
        rows = [meta.row_group(i).num_rows for i in range(meta.num_row_groups)]
        assert all(r == 100 for r in rows[:-1]) and rows[-1] <= 100
        assert path.name.endswith("-00000-of-00001.parquet")


def test_shards_stay_within_the_limit_when_the_plan_underestimates(
    dataset: Path, source: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Shards are planned from file sizes; if that estimate falls short, the writer still
    starts a new file before the limit, and the files are numbered in order."""
    monkeypatch.setattr(parquet, "file_size", lambda root, rel: 0)
    out = tmp_path / "hub"
    report = stage_hub_folder(
        dataset, out, PublishOptions(REPO_ID, max_shard_mb=0.5, rows_per_group=10)
    )
    train = sorted((out / "data" / "satellite-view").glob("train-*.parquet"))
    n = len(train)
    assert n > 1
    assert [p.name for p in train] == [f"train-{i:05d}-of-{n:05d}.parquet" for i in range(n)]
    rows = sum(pq.ParquetFile(p).metadata.num_rows for p in train)
    assert rows == len(expected_rows(source, "satellite-view", "train"))
    for path in out.rglob("*.parquet"):
        assert path.stat().st_size <= 500_000, path
    assert not [p for p in out.rglob("*") if p.name.endswith((".partial", ".part"))]
    assert report.file_count == len(list(out.rglob("*.parquet"))) + 2


@pytest.mark.parametrize("workers", [1, 2])
def test_unreadable_image_in_a_worker_leaves_nothing(
    dataset: Path, tmp_path: Path, workers: int
) -> None:
    """A file that exists (its size is known) but cannot be read fails inside a work unit:
    one DatasetError, and no staged file or folder is left behind."""
    root = tmp_path / "unreadable"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str)
    bad = root / meta["sat_path"].iloc[len(meta) - 1]
    bad.unlink()
    bad.mkdir()  # stat works, reading fails
    out = tmp_path / "new" / "hub"
    with pytest.raises(DatasetError, match="cannot read"):
        stage_hub_folder(root, out, PublishOptions(REPO_ID, scheduler=Scheduler(workers=workers)))
    assert not (tmp_path / "new").exists()


def test_embedded_tiles(dataset: Path, source: pd.DataFrame, tmp_path: Path) -> None:
    out = tmp_path / "embed"
    stage(dataset, out, tiles="embed")
    assert not (out / "data" / "tiles").exists()
    assert [c["config_name"] for c in front_matter(out)["configs"]] == [
        "satellite-view",
        "uav-view",
    ]
    part = load(out, "satellite-view", tmp_path / "cache")["test"]
    row = part[0]
    want = expected_rows(source, "satellite-view", "test").iloc[0]
    tile = read_bgr(dataset / want["p2_path"])
    assert np.array_equal(np.asarray(row["p2"].convert("RGB"))[..., ::-1], tile)
