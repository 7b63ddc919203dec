"""A synthetic city's query epoch (recipe key ``synthetic.query``) built through the query seam:
cities/{city}/query.tif and query_change.tif, a query_path patch per sample, the drawn values in
city.json and every sample JSON; nothing else of the build changes."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rasterio
import yaml

from bearing_data.build import build_recipe_file
from bearing_data.schemas import validator
from bearing_data.sources.synth.epoch import generate_query_epoch
from bearing_data.sources.synth.epoch_spec import QueryEpochSpec
from bearing_data.validation import check_dataset

SIZE, SEED = 768, 3


def build(tmp: Path, name: str, query: dict[str, Any] | None) -> Path:
    synthetic: dict[str, Any] = {"seed": SEED, "size": SIZE}
    if query is not None:
        synthetic["query"] = query
    recipe = {"name": "qe", "seed": 5, "sampling": {"per_block": 3},
              "cities": [{"id": "q1bc", "synthetic": synthetic}]}  # fmt: skip
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(recipe))
    out = tmp / name
    build_recipe_file(path, out)
    return out


def digests(root: Path, folder: str) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted((root / folder).rglob("*"))
        if p.is_file()
    }


def test_query_epoch_changes_nothing_else_and_is_recorded(tmp_path: Path) -> None:
    plain = build(tmp_path, "plain", None)
    epoch = build(tmp_path, "epoch", {"gap": 0.5})
    for folder in ("tiles", "sat"):  # tiles, satellite-view patches and their JSON minus one key
        a, b = digests(plain, folder), digests(epoch, folder)
        assert a.keys() == b.keys()
        for rel in a:
            if rel.endswith(".json"):
                left = json.loads((plain / rel).read_text())
                right = json.loads((epoch / rel).read_text())
                right.pop("query_path"), right.pop("query_epoch")
                assert left == right, rel
            else:
                assert a[rel] == b[rel], rel
    for rel in ("cities/q1bc/rsi.tif", "cities/q1bc/dsm.tif", "tiles.csv", "blocks.csv"):
        assert (plain / rel).read_bytes() == (epoch / rel).read_bytes(), rel

    expected = generate_query_epoch(SIZE, 0.25, SEED, QueryEpochSpec.from_dict({"gap": 0.5}))
    with rasterio.open(epoch / "cities/q1bc/query.tif") as ds:
        assert np.array_equal(np.moveaxis(ds.read(), 0, -1), expected.rgb)
    with rasterio.open(epoch / "cities/q1bc/query_change.tif") as ds:
        assert np.array_equal(ds.read(1) == 1, expected.change_mask)
    record = json.loads((epoch / "cities/q1bc/city.json").read_text())["query"]
    assert record["kind"] == "synthetic" and record["params"] == json.loads(
        json.dumps(expected.params)
    )
    meta = pd.read_csv(epoch / "metadata.csv", dtype=str)
    assert meta["query_path"].str.startswith("query/q1bc/").all()
    epoch_schema = validator("query-epoch")
    for rel in meta["json_path"]:
        sample = json.loads((epoch / rel).read_text())
        assert sample["query_epoch"] == record["params"]
        epoch_schema.validate(sample["query_epoch"])
    assert check_dataset(epoch).ok


def test_gap_zero_query_patches_are_the_satellite_view_patches(tmp_path: Path) -> None:
    root = build(tmp_path, "zero", {"gap": 0.0})
    meta = pd.read_csv(root / "metadata.csv", dtype=str)
    for sat, query in zip(meta["sat_path"], meta["query_path"], strict=True):
        assert (root / sat).read_bytes() == (root / query).read_bytes()
    with rasterio.open(root / "cities/q1bc/query_change.tif") as ds:
        assert not ds.read(1).any()
