"""The model commands as library calls: each checks its values, runs, and writes its files.

``bearing-data train``, ``predict``, ``features`` and ``model-info`` parse their options and
call one function here, so a Python caller gets the same checks, errors and files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data.errors import ParameterError
from bearing_data.evaluation.reports import write_predictions
from bearing_data.io.codecs import json_bytes, write_atomic
from bearing_data.io.staging import check_output_path
from bearing_data.progress import NULL_PROGRESS, Progress

from .checkpoints import check_run_dataset, load_run
from .config import apply_overrides, load_config
from .data import SampleTable
from .features import FeatureTable, compute_features
from .info import ModelInfo, model_info
from .predict import dataset_tile_ids, predict_table
from .train import TrainResult, train

__all__ = [
    "PredictResult",
    "features_path",
    "measure_model",
    "predict_split",
    "train_from_config",
    "write_features",
]


def train_from_config(
    dataset: Path,
    config: Path,
    out: Path,
    *,
    overrides: Sequence[str] = (),
    backbone_weights: Path | None = None,
    device: str | None = None,
    max_minutes: float | None = None,
    **options: Any,
) -> TrainResult:
    """Train with a config file plus ``SECTION.KEY=VALUE`` overrides; the weights file, the
    device and the time limit are overrides of ``model.backbone_weights``, ``train.device``
    and ``train.max_minutes``. ``options`` go to :func:`~.train.train` (``resume``,
    ``overwrite``, ``progress``, ``log``, ``path_root``)."""
    items = list(overrides)
    if backbone_weights is not None:
        items.append(f"model.backbone_weights={json.dumps(str(backbone_weights))}")
    if device is not None:
        items.append(f"train.device={device}")
    if max_minutes is not None:
        items.append(f"train.max_minutes={max_minutes}")
    return train(dataset, apply_overrides(load_config(config), items), out, **options)


@dataclass(frozen=True)
class PredictResult:
    """What ``predict`` wrote: the predictions, the seconds spent, the file."""

    predictions: pd.DataFrame
    seconds: float
    path: Path


def predict_split(
    run: Path,
    dataset: Path,
    out: Path,
    *,
    split: str = "test",
    checkpoint: str = "best",
    features: Path | None = None,
    view: str | None = None,
    table: str | None = None,
    batch_size: int = 64,
    device: str | None = None,
    threads: int = 2,
    path_root: Path | None = None,
    progress: Progress = NULL_PROGRESS,
) -> PredictResult:
    """Predict a split with a trained run and write the evaluator's predictions file; a run
    trained on another dataset or split of ``dataset`` is refused (its fingerprint)."""
    check_output_path(out, "--out")
    loaded = load_run(run, checkpoint, device or "cpu", threads)
    check_run_dataset(loaded, dataset)
    sample_table = SampleTable.from_source(
        dataset, split, view=view or loaded.config.data.view, table=table, path_root=path_root
    )
    feats = tile_ids = None
    if features is not None:
        feats = FeatureTable.load(features)
        tile_ids = dataset_tile_ids(dataset, sample_table)
    df, seconds = predict_table(
        loaded, sample_table, batch_size=batch_size, features=feats, tile_ids=tile_ids,
        progress=progress,
    )  # fmt: skip
    write_predictions(df, out)
    return PredictResult(df, seconds, out)


def features_path(run: Path, out: Path | None = None) -> Path:
    """Where the feature table goes: ``out``, else ``features.npz`` beside the checkpoint."""
    return out or (run if run.is_dir() else run.parent) / "features.npz"


def write_features(
    run: Path,
    dataset: Path,
    out: Path,
    *,
    checkpoint: str = "best",
    batch_size: int = 64,
    device: str | None = None,
    threads: int = 2,
    progress: Progress = NULL_PROGRESS,
) -> FeatureTable:
    """Every tile's GLUF vector into a feature table file (``out``); a run trained on another
    dataset or split is refused."""
    check_output_path(out, "--out")
    loaded = load_run(run, checkpoint, device or "cpu", threads)
    check_run_dataset(loaded, dataset)
    table = compute_features(
        loaded.model, dataset, checkpoint=loaded.checkpoint, batch_size=batch_size,
        device=loaded.device, progress=progress,
    )  # fmt: skip
    table.save(out)
    return table


def measure_model(
    *,
    config: Path | None = None,
    run: Path | None = None,
    overrides: Sequence[str] = (),
    image_size: int = 256,
    repeat: int = 30,
    threads: int = 2,
    device: str = "cpu",
    json_out: Path | None = None,
) -> ModelInfo:
    """The efficiency figures of a config (random weights) or of a run's best checkpoint;
    also written as JSON to ``json_out``."""
    if json_out is not None:
        check_output_path(json_out, "--json")
    if (config is None) == (run is None):
        raise ParameterError("give exactly one of --config and --run")
    if overrides and config is None:
        raise ParameterError("--set needs --config")
    if run is not None:
        loaded = load_run(run, "best", device, threads)
        model_cfg, net = loaded.config.model, loaded.model
    elif config is not None:
        model_cfg, net = apply_overrides(load_config(config), list(overrides)).model, None
    info = model_info(
        model_cfg, image_size=image_size, repeat=repeat, threads=threads, device=device, model=net
    )
    if json_out is not None:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(json_out, json_bytes(info.to_dict(), indent=True))
    return info
