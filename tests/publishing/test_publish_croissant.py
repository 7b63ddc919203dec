"""publish writes croissant.json into the staged Parquet folder: it validates with
mlcroissant, its record sets load (rows per split as the dataset's split column says, images
as the shards hold them) and every staged file is listed with its sha256."""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Any

import mlcroissant as mlc
import pandas as pd
import pyarrow.parquet as pq
import pytest
from PIL import Image

from .conftest import SPLIT_OF, expected_rows, stage


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def test_hub_croissant_validates_and_loads(hub_a: Path, source: pd.DataFrame) -> None:
    doc = json.loads((hub_a / "croissant.json").read_text())
    objects = {d["contentUrl"]: d for d in doc["distribution"] if d["@type"] == "cr:FileObject"}
    staged = {p.relative_to(hub_a).as_posix() for p in hub_a.rglob("*") if p.is_file()}
    assert set(objects) == staged - {"croissant.json", ".bearing-publish.json"}
    for rel, obj in objects.items():
        assert obj["sha256"] == hashlib.sha256((hub_a / rel).read_bytes()).hexdigest()
    assert doc["url"] == "https://huggingface.co/datasets/tester/bearing-demo"
    ds = mlc.Dataset(jsonld=str(hub_a / "croissant.json"))
    assert not ds.metadata.issues.errors
    for config in ("satellite-view", "uav-view"):
        rows = list(ds.records(record_set=config))
        got = pd.Series([_text(r[f"{config}/split"]) for r in rows]).value_counts().to_dict()
        want = {
            split: len(expected_rows(source, config, split))
            for split in set(SPLIT_OF.values())
            if len(expected_rows(source, config, split))
        }
        assert got == want
        first = rows[0]
        sid = _text(first[f"{config}/sample_id"])
        table = pq.read_table(hub_a / "data" / config).to_pandas()
        row = table[table["sample_id"] == sid].iloc[0]
        assert first[f"{config}/lon"] == pytest.approx(row["lon"], abs=0)
        shard_image = Image.open(io.BytesIO(row["image"]["bytes"]))
        assert first[f"{config}/image"].size == shard_image.size
        assert list(first[f"{config}/image"].getdata())[:50] == list(shard_image.getdata())[:50]
    tiles = list(ds.records(record_set="tiles"))
    assert len(tiles) == len(pq.read_table(hub_a / "data" / "tiles"))


def test_imagefolder_has_no_croissant_and_says_so(dataset: Path, tmp_path: Path) -> None:
    report = stage(dataset, tmp_path / "imf", fmt="imagefolder")
    assert not (tmp_path / "imf" / "croissant.json").exists()
    assert any("croissant.json is written for --format parquet only" in n for n in report.notes)
