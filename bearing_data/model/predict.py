"""Inference: load a run's checkpoint, predict a split, write the evaluator's predictions file.

Tiles are encoded once each (or looked up in a feature table), queries in batches; the output
has the columns of ``schemas/predictions.schema.json`` (``sample_id, x_pred, y_pred, cos_pred,
sin_pred``) plus ``psg_x``, ``psg_y`` (the PSG coordinate q, when the model has PSG).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from numpy.typing import NDArray

from bearing_data.errors import DatasetError, ParameterError

from .config import Config, config_from_dict
from .data import SampleTable, load_many, load_rgb, to_tensor
from .features import FeatureTable, encode_images, file_sha256
from .network import BearingUAV, build_model
from .train import CHECKPOINT_FORMAT, resolve_device

__all__ = ["LoadedRun", "checkpoint_path", "dataset_tile_ids", "load_run", "predict_table"]


@dataclass
class LoadedRun:
    """A model restored from a run folder (or a checkpoint file)."""

    model: BearingUAV
    config: Config
    checkpoint: Path
    device: torch.device


def checkpoint_path(run: Path, which: str = "best") -> Path:
    """The checkpoint file of a run: ``best`` / ``last`` in a run folder, or a ``.pt`` file."""
    run = Path(run)
    if run.is_file():
        return run
    if which not in ("best", "last"):
        raise ParameterError(f"--checkpoint '{which}' is unknown", "use best or last")
    path = run / f"{which}.pt"
    if not path.is_file():
        raise DatasetError(
            f"'{run}' has no {which}.pt", "train a model first ('bearing-data train')"
        )
    return path


def load_run(
    run: Path | str, which: str = "best", device: str = "cpu", threads: int | None = None
) -> LoadedRun:
    """The model of a run folder (eval mode, on ``device``)."""
    if threads is not None and threads < 0:
        raise ParameterError(f"--threads is {threads}", "give 1 or more (0: torch's default)")
    if threads:
        torch.set_num_threads(threads)
    path = checkpoint_path(Path(run), which)
    dev = resolve_device(device)
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # corrupt or foreign files raise many kinds
        raise DatasetError(f"cannot read checkpoint '{path}': {exc}") from exc
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise DatasetError(f"'{path}' is not a bearing-data model checkpoint")
    cfg = config_from_dict(state["config"])
    model = build_model(cfg.model, load_weights=False)
    model.load_state_dict(state["model"])
    model.to(dev).eval()
    return LoadedRun(model, cfg, path, dev)


@torch.no_grad()
def predict_table(
    loaded: LoadedRun,
    table: SampleTable,
    *,
    batch_size: int = 64,
    features: FeatureTable | None = None,
    tile_ids: list[str] | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[pd.DataFrame, float]:
    """Predictions for every row of ``table``; returns the frame and the seconds spent.

    With ``features`` (and ``tile_ids``, the table id of each of ``table.tile_paths``) tile
    vectors come from the feature table instead of being encoded.
    """
    model, dev = loaded.model, loaded.device
    size = loaded.config.model.image_size
    model.eval()
    t0 = time.perf_counter()
    if features is not None:
        if tile_ids is None:
            raise ParameterError("tile_ids are needed to look tiles up in a feature table")
        _check_table(features, loaded)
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
        if progress:
            progress(len(paths))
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


def _check_table(features: FeatureTable, loaded: LoadedRun) -> None:
    """Refuse a feature table made by another checkpoint or for another input size."""
    sha = features.meta.get("checkpoint_sha256")
    if sha and sha != file_sha256(loaded.checkpoint):
        raise DatasetError(
            "the feature table was computed with another checkpoint",
            "recompute it with 'bearing-data features RUN DATASET'",
        )
    if (
        int(features.meta.get("gluf_dim", loaded.config.model.gluf_dim))
        != loaded.config.model.gluf_dim
    ):
        raise DatasetError("the feature table's vector width differs from the model's")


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
