"""The imagefolder format: five image columns per config and split, and the same bytes for any
number of workers."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from bearing_data.parallel import Scheduler

from .conftest import digest_tree, expected_rows, front_matter, load, stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


def test_imagefolder_bytes_do_not_depend_on_workers(dataset: Path, tmp_path: Path) -> None:
    one = stage(dataset, tmp_path / "one", fmt="imagefolder")
    two = stage(dataset, tmp_path / "two", fmt="imagefolder", scheduler=Scheduler(workers=2))
    assert digest_tree(tmp_path / "one") == digest_tree(tmp_path / "two")
    assert one.parts == two.parts and len(one.files) > 100


def test_imagefolder_loads_with_five_image_columns(
    dataset: Path, source: pd.DataFrame, tmp_path: Path
) -> None:
    out = tmp_path / "folder"
    report = stage(dataset, out, fmt="imagefolder", license="cc-by-4.0")
    assert report.fmt == "imagefolder"
    assert front_matter(out)["license"] == "cc-by-4.0"
    head = (out / "satellite-view" / "train" / "metadata.csv").read_text().split("\n")[0]
    assert head.startswith("file_name,p1_file_name,p2_file_name,p3_file_name,p4_file_name,")
    for config in ("satellite-view", "uav-view"):
        ds = load(out, config, tmp_path / "cache")
        assert set(ds) == {"train", "validation", "test"}
        for split, part in ds.items():
            want = expected_rows(source, config, split)
            assert part.num_rows == len(want)
            for name in ("image", "p1", "p2", "p3", "p4"):
                assert isinstance(part.features[name], datasets.Image), name
            row = part[0]
            assert row["sample_id"] == want.iloc[0]["sample_id"]
            assert row["x_norm"] == float(want.iloc[0]["x_norm"])
            assert row["image"].size == (256, 256)
            assert row["p4"].size == (256, 256)
    direct = datasets.load_dataset(
        "imagefolder", data_dir=str(out / "satellite-view"), cache_dir=str(tmp_path / "c2")
    )
    assert direct["train"].num_rows == len(expected_rows(source, "satellite-view", "train"))
