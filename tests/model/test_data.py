"""The data side: split tables, items and shared-tile batches, block batches, the 90-degree
world rotation, reference-layout tables, configs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

torch = pytest.importorskip("torch")

from bearing_data.errors import DatasetError, ParameterError  # noqa: E402
from bearing_data.export import export_reference  # noqa: E402
from bearing_data.model import (  # noqa: E402
    BearingDataset,
    BlockBatchSampler,
    SampleTable,
    apply_overrides,
    config_from_dict,
    load_config,
    rotate_batch90,
)

REPO = Path(__file__).resolve().parents[2]


def test_split_table_and_items(tiny_dataset: Path) -> None:
    meta = pd.read_csv(tiny_dataset / "metadata.csv", dtype={"sample_id": str})
    table = SampleTable.from_source(tiny_dataset, "train")
    rows = meta[meta["split"] == "train"]
    assert table.sample_ids == rows["sample_id"].tolist()
    assert np.allclose(table.targets, rows[["x_norm", "y_norm", "x_cosa", "y_sina"]].to_numpy())
    assert np.allclose(table.metres_per_unit, 128 * 0.25, rtol=1e-3)  # true gsd per sample
    ds = BearingDataset(table, 32)
    item = ds[0]
    assert item["query"].shape == (3, 32, 32) and item["tiles"].shape == (4, 3, 32, 32)
    assert float(item["query"].min()) >= 0.0 and float(item["query"].max()) <= 1.0
    batch = ds.__getitems__([0, 1, 2, 3])
    assert batch["query"].shape == (4, 3, 32, 32)
    assert batch["tiles"].shape[0] <= 16 and batch["tile_index"].shape == (4, 4)
    for j in range(4):  # the shared-tile batch rebuilds every sample's own tiles
        assert torch.equal(batch["tiles"][batch["tile_index"][j]], ds[j]["tiles"])
    lazy = BearingDataset(table, 32, preload=False)
    assert torch.equal(lazy[1]["query"], ds[1]["query"])


def test_sat_view_and_missing_split(tiny_dataset: Path) -> None:
    t = SampleTable.from_source(tiny_dataset, "test", view="sat")
    assert all("/sat/" in str(p) for p in t.query_paths)
    uav = SampleTable.from_source(tiny_dataset, "train", view="uav")  # samples with a view
    assert len(uav) == 4 and all("uav" in str(p) for p in uav.query_paths)
    assert set(uav.sample_ids) < set(SampleTable.from_source(tiny_dataset, "train").sample_ids)
    with pytest.raises(ParameterError, match="not a split"):
        SampleTable.from_source(tiny_dataset, "nope")


def test_query_view_reads_the_query_epoch_patches(query_dataset: Path, tiny_dataset: Path) -> None:
    meta = pd.read_csv(query_dataset / "metadata.csv", dtype=str, keep_default_na=False)
    rows = meta[meta["split"] == "train"]
    table = SampleTable.from_source(query_dataset, "train", view="query")
    assert table.query_paths == [query_dataset / p for p in rows["query_path"]]
    assert all("/query/" in str(p) for p in table.query_paths)
    sat = SampleTable.from_source(query_dataset, "train", view="sat")
    assert table.sample_ids == sat.sample_ids and np.array_equal(table.targets, sat.targets)
    q, s = BearingDataset(table, 64)[0]["query"], BearingDataset(sat, 64)[0]["query"]
    assert float((q - s).abs().mean()) * 255 > 15  # another epoch at gap 1.0
    with pytest.raises(DatasetError, match="no 'query_path' column"):
        SampleTable.from_source(tiny_dataset, "train", view="query")  # no query epoch


def test_block_batch_sampler_covers_every_sample_once() -> None:
    keys = [("c", b % 5, 0) for b in range(40)]
    sampler = BlockBatchSampler(keys, batch_size=8, per_block=4, seed=3, drop_last=False)
    batches = list(sampler)
    flat = sorted(i for b in batches for i in b)
    assert flat == list(range(40))
    assert len(batches) == len(sampler) == 5
    blocks_per_batch = [len({keys[i] for i in b}) for b in batches]
    assert max(blocks_per_batch) <= 3  # 4 + 4 samples from two blocks (chunks may straddle)
    sampler.set_epoch(1)
    assert [b for b in sampler] != batches
    sampler.set_epoch(0)
    assert list(sampler) == batches


def test_rotate90_turns_the_world_about_the_block_centre() -> None:
    """Tiles rotated and re-slotted equal the turned mosaic cut into tiles; labels follow."""
    g = torch.Generator().manual_seed(0)
    tiles = torch.rand(4, 3, 6, 6, generator=g)
    batch = {
        "tiles": tiles,
        "tile_index": torch.tensor([[0, 1, 2, 3]]),
        "position": torch.tensor([[0.5, -0.25]]),  # right of and above the centre
        "heading": torch.tensor([[1.0, 0.0]]),  # theta 0: heading north
    }
    out = rotate_batch90(batch, 1)
    t = out["tiles"][out["tile_index"][0]]
    mosaic = torch.cat([torch.cat([tiles[0], tiles[1]], 2), torch.cat([tiles[2], tiles[3]], 2)], 1)
    turned = torch.rot90(mosaic, -1, dims=(1, 2))  # clockwise on screen
    cut = [turned[:, :6, :6], turned[:, :6, 6:], turned[:, 6:, :6], turned[:, 6:, 6:]]
    for j in range(4):
        assert torch.equal(t[j], cut[j])
    assert torch.allclose(out["position"], torch.tensor([[0.25, 0.5]]))  # now below, right
    assert torch.allclose(out["heading"], torch.tensor([[0.0, -1.0]]), atol=1e-6)  # east
    four = rotate_batch90(batch, 4)
    assert four is batch


def test_reference_layout_table(tiny_dataset: Path, tmp_path: Path) -> None:
    export_reference(tiny_dataset, tmp_path / "ref", paths="relative")
    csv = next((tmp_path / "ref").rglob("metadata.csv"))
    ref = SampleTable.from_source(csv, "all")
    assert len(ref) == 24 and all(p.is_file() for p in ref.query_paths[:3])
    own = SampleTable.from_source(tiny_dataset, "all")
    assert np.allclose(np.sort(ref.targets, axis=0), np.sort(own.targets, axis=0))
    parts = [len(SampleTable.from_source(csv, s)) for s in ("train", "val", "test")]
    assert sum(parts) == 24 and parts[0] > parts[2] > 0
    with pytest.raises(DatasetError, match="uav_path"):
        SampleTable.from_source(csv, "all", view="uav")


def test_configs_load_and_reject_unknown_keys(tmp_path: Path) -> None:
    tiny = load_config(REPO / "recipes" / "model-tiny.yaml")
    paper = load_config(REPO / "recipes" / "model-vgg16.yaml")
    assert tiny.model.backbone == "tiny" and paper.model.backbone == "vgg16"
    assert paper.model.head_dims == [2050, 1024, 256, 64, 2]
    assert paper.model.rce_dims == [2, 64, 256, 1024]
    assert (paper.train.lr, paper.train.batch_size, paper.train.epochs) == (5e-5, 16, 100)
    assert paper.train.loss_weights == tiny.train.loss_weights == [0.8, 0.2]
    bad: list[tuple[dict[str, Any], str]] = [
        ({"model": {"clusterz": 4}}, "model.clusterz' is unknown"),
        ({"modle": {}}, "'modle' is unknown"),
        ({"model": {"backbone": "vgg19"}}, "model.backbone"),
        ({"train": {"lr": "fast"}}, "train.lr"),
        ({"train": {"loss_weights": [1.0]}}, "loss_weights"),
        ({"model": {"clusters": 3, "dim": 5, "attention_reduction": 2}}, "attention_reduction"),
    ]
    for raw, text in bad:
        with pytest.raises(ParameterError, match=text) as info:
            config_from_dict(raw)
        assert "\n" not in str(info.value)
    cfg = apply_overrides(tiny, ["train.lr=5e-4", "model.psg=false", "train.loss_weights=[1, 0]"])
    assert (cfg.train.lr, cfg.model.psg, cfg.train.loss_weights) == (5e-4, False, [1.0, 0.0])
    with pytest.raises(ParameterError, match="unknown"):
        apply_overrides(tiny, ["train.lrr=1"])
    path = tmp_path / "c.yaml"
    path.write_text("model: {dim: 8}\ntrain: {lr: 5e-5}\n")
    assert load_config(path).train.lr == 5e-5  # PyYAML reads 5e-5 as text
