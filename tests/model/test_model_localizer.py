"""The feature table and the ``bearing-uav`` localizer: the same predictions as ``predict``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

torch = pytest.importorskip("torch")

from bearing_data.evaluation import EvalDataset, make_localizer  # noqa: E402
from bearing_data.geometry import BlockIndex  # noqa: E402
from bearing_data.model import (  # noqa: E402
    FeatureTable,
    block_tile_ids,
)

from .conftest import ok  # noqa: E402

torch.set_num_threads(2)


def test_feature_table_predictions_match_and_localizer(
    trained_run: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    feats = tmp_path / "features.npz"
    ok("features", trained_run, tiny_dataset, "--out", feats)
    table = FeatureTable.load(feats)
    assert len(table) == 9 and table.vectors.shape == (9, 32)
    assert np.allclose(np.linalg.norm(table.vectors, axis=1), 1.0, atol=1e-5)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ok("predict", trained_run, tiny_dataset, "--out", a)
    ok("predict", trained_run, tiny_dataset, "--out", b, "--features", feats)
    pa, pb = pd.read_csv(a), pd.read_csv(b)
    assert np.allclose(pa.iloc[:, 1:].to_numpy(), pb.iloc[:, 1:].to_numpy(), atol=1e-5)

    loc = make_localizer("bearing-uav", run=str(trained_run), features=str(feats))
    ds = EvalDataset(tiny_dataset)
    rows = ds.split("test")
    row = rows.iloc[0]
    ctx = ds.block_context(
        str(row["city_id"]), BlockIndex(int(row["block_x"]), int(row["block_y"]))
    )
    assert block_tile_ids(ctx) == [
        t.name(ctx.city_id) for t in ds.city(ctx.city_id).grid.block_tiles(ctx.block)
    ]
    from bearing_data.io.codecs import read_image

    p = loc.predict(read_image(tiny_dataset / str(row["target_path"])), ctx)
    ref = pa.set_index("sample_id").loc[str(row["sample_id"])]
    assert np.allclose([p.x, p.y, p.cos, p.sin], ref[["x_pred", "y_pred", "cos_pred", "sin_pred"]],
                       atol=1e-4)  # fmt: skip
    no_table = make_localizer("bearing-uav", run=str(trained_run))  # tiles encoded on the fly
    q = no_table.predict(read_image(tiny_dataset / str(row["target_path"])), ctx)
    assert np.allclose([q.x, q.y], [p.x, p.y], atol=1e-4)


def test_the_entry_point_loads_the_factory_only_when_asked() -> None:
    from importlib.metadata import EntryPoint

    from bearing_data.errors import ParameterError
    from bearing_data.evaluation.registry import _entry_point_factory

    ep = EntryPoint(
        "bearing-uav",
        "bearing_data.model.localizer:bearing_uav_localizer",
        "bearing_data.localizers",
    )
    with pytest.raises(ParameterError, match="needs its run folder"):
        _entry_point_factory(ep)()
