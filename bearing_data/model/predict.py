"""Inference: predict a split with a loaded run, in the evaluator's predictions columns.

Tiles are encoded once each (or looked up in a feature table), queries in batches; the output
has the columns of ``schemas/predictions.schema.json`` (``sample_id, x_pred, y_pred, cos_pred,
sin_pred``) plus ``psg_x``, ``psg_y`` (the PSG coordinate q, when the model has PSG).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from numpy.typing import NDArray

from bearing_data.errors import DatasetError, ParameterError
from bearing_data.progress import NULL_PROGRESS, Progress

from .checkpoints import LoadedRun
from .data import SampleTable, load_many, load_rgb, to_tensor
from .features import FeatureTable, check_feature_table, encode_images

__all__ = ["dataset_tile_ids", "predict_table"]


@torch.no_grad()
def predict_table(
    loaded: LoadedRun,
    table: SampleTable,
    *,
    batch_size: int = 64,
    features: FeatureTable | None = None,
    tile_ids: list[str] | None = None,
    progress: Progress = NULL_PROGRESS,
) -> tuple[pd.DataFrame, float]:
    """Predictions for every row of ``table``; returns the frame and the seconds spent.

    With ``features`` (and ``tile_ids``, the table id of each of ``table.tile_paths``) tile
    vectors come from the feature table instead of being encoded.
    """
    model, dev = loaded.model, loaded.device
    size = loaded.config.model.image_size
    model.eval()
    t0 = time.perf_counter()
    progress.start("predict", len(table))
    if features is not None:
        if tile_ids is None:
            raise ParameterError("tile_ids are needed to look tiles up in a feature table")
        check_feature_table(features, loaded)
        tile_vec = features.lookup(tile_ids)
    else:
        tile_vec = encode_images(model, load_many(table.tile_paths, size), batch_size, dev)
    tiles_t = torch.from_numpy(tile_vec).to(dev)
    pos_all, head_all, q_all = [], [], []
    for k in range(0, len(table), batch_size):
        paths = table.query_paths[k : k + batch_size]
        queries = np.stack([load_rgb(p, size) for p in paths])
        u = model.encode(to_tensor(queries).to(dev))
        idx = torch.from_numpy(table.tile_index[k : k + batch_size]).to(dev)
        out = model.fuse(u, tiles_t[idx])
        pos_all.append(out.position.float().cpu().numpy())
        head_all.append(out.heading.float().cpu().numpy())
        if out.psg_coord is not None:
            q_all.append(out.psg_coord.float().cpu().numpy())
        progress.advance(len(paths))
    seconds = time.perf_counter() - t0
    pos: NDArray[np.float32] = np.concatenate(pos_all)
    head: NDArray[np.float32] = np.concatenate(head_all)
    df = pd.DataFrame(
        {
            "sample_id": table.sample_ids,
            "x_pred": pos[:, 0].astype(np.float64),
            "y_pred": pos[:, 1].astype(np.float64),
            "cos_pred": head[:, 0].astype(np.float64),
            "sin_pred": head[:, 1].astype(np.float64),
        }
    )
    if q_all:
        q = np.concatenate(q_all)
        df["psg_x"], df["psg_y"] = q[:, 0].astype(np.float64), q[:, 1].astype(np.float64)
    return df, seconds


def dataset_tile_ids(dataset: Path, table: SampleTable) -> list[str]:
    """The ``tiles.csv`` id of each of ``table.tile_paths`` (a bearing-data dataset)."""
    from bearing_data import layout
    from bearing_data.io.tables import read_table

    tiles = read_table(dataset / layout.TILES_TABLE)
    by_path = {
        (dataset / str(p)).resolve(): str(t)
        for t, p in zip(tiles["tile_id"], tiles["path"], strict=True)
    }
    try:
        return [by_path[p.resolve()] for p in table.tile_paths]
    except KeyError as exc:
        raise DatasetError(f"tiles.csv has no tile at {exc}") from exc
