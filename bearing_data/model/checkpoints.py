"""The run folder: checkpoints, the metric history, the loss curve, and the torch device.

A run folder holds everything a run writes::

    RUN/config.yaml      the resolved config (loads back with load_config)
    RUN/last.pt          the latest state: model, optimiser, scheduler, step, history (resume)
    RUN/best.pt          the model with the lowest validation loss so far (small: no optimiser)
    RUN/metrics.csv      one row per training log point and per validation
    RUN/metrics.json     the same history plus the run summary
    RUN/loss.png         training and validation loss curves
    RUN/fingerprint.json the dataset/split fingerprint the run was trained on (also in every
                         checkpoint, key ``dataset_fingerprint``)

:func:`load_run` restores a run's model for inference; :func:`check_run_dataset` refuses a
run whose recorded fingerprint differs from a dataset's current one (a checkpoint from before
fingerprints is refused too: it cannot be shown to be trained on this split). Every file is
written with :func:`bearing_data.io.codecs.write_atomic`, so an interrupted run never leaves
half a checkpoint.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from bearing_data import __version__
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.io.codecs import json_bytes, write_atomic
from bearing_data.splits.fingerprint import (
    FINGERPRINT_FORMAT,
    SplitFingerprint,
    check_fingerprint,
    dataset_fingerprint,
)

from .config import Config, config_from_dict, config_to_dict
from .network import BearingUAV, build_model

__all__ = [
    "CHECKPOINT_FORMAT",
    "FINGERPRINT_FILE",
    "FINGERPRINT_KEY",
    "RUN_FILES",
    "LoadedRun",
    "check_run_dataset",
    "check_run_dir",
    "checkpoint_path",
    "load_run",
    "plot_history",
    "resolve_device",
    "run_fingerprint",
    "save_checkpoint",
    "write_history",
]

CHECKPOINT_FORMAT = "bearing-uav-checkpoint/1"
#: The checkpoint key (and run file) holding the dataset/split fingerprint of the training data.
FINGERPRINT_KEY = "dataset_fingerprint"
FINGERPRINT_FILE = "fingerprint.json"
#: The files a run writes besides its config (removed by ``overwrite``).
RUN_FILES = ("last.pt", "best.pt", "metrics.csv", "metrics.json", "loss.png", FINGERPRINT_FILE)
_METRIC_COLUMNS = (
    "kind", "step", "epoch", "elapsed_s", "lr", "loss", "loss_pos", "loss_head",
    "mle_m", "mhe_deg", "recall1", "samples_per_s",
)  # fmt: skip


def resolve_device(name: str) -> torch.device:
    """A torch device from ``cpu`` / ``cuda`` / ``cuda:N``, refusing CUDA when absent."""
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ParameterError(f"device '{name}' was asked for but CUDA is not available", "use cpu")
    if not (name == "cpu" or name.startswith("cuda")):
        raise ParameterError(f"device '{name}' is unknown", "use cpu or cuda")
    return torch.device(name)


def check_run_dir(run: Path, resume: bool, overwrite: bool) -> None:
    """Refuse a run folder that is a file, has nothing to resume, or holds a run already;
    with ``overwrite`` (and no ``resume``) remove the old run's files."""
    if run.exists() and not run.is_dir():
        raise OutputPathError(f"'{run}' is a file", "give a folder for the run")
    has_state = (run / "last.pt").is_file()
    if resume and not has_state:
        raise OutputPathError(f"'{run}' has no last.pt to resume from", "start without --resume")
    if has_state and not resume and not overwrite:
        raise OutputPathError(
            f"'{run}' already holds a run (last.pt)",
            "pass --resume to continue it or --overwrite to start again",
        )
    if overwrite and not resume:
        for name in RUN_FILES:
            (run / name).unlink(missing_ok=True)


def save_checkpoint(
    path: Path, model: BearingUAV, cfg: Config, extra: dict[str, Any] | None = None
) -> None:
    """A model checkpoint (config + weights + ``extra``) written atomically."""
    state = {
        "format": CHECKPOINT_FORMAT,
        "bearing_data_version": __version__,
        "config": config_to_dict(cfg),
        "model": model.state_dict(),
    }
    buf = io.BytesIO()
    torch.save({**state, **(extra or {})}, buf)
    write_atomic(path, buf.getvalue())


@dataclass
class LoadedRun:
    """A model restored from a run folder (or a checkpoint file)."""

    model: BearingUAV
    config: Config
    checkpoint: Path
    device: torch.device
    #: The recorded ``dataset_fingerprint`` (None: a checkpoint from before fingerprints).
    fingerprint: dict[str, Any] | None = None


def run_fingerprint(dataset: Path) -> dict[str, Any]:
    """What a run records about its training data: the dataset's fingerprint, or (for a
    reference-layout CSV, which has none) a record with ``fingerprint`` null."""
    fp: SplitFingerprint | None = dataset_fingerprint(Path(dataset))
    if fp is not None:
        return fp.to_dict()
    return {"format": FINGERPRINT_FORMAT, "fingerprint": None, "source": "reference-layout csv"}


def check_run_dataset(loaded: LoadedRun, dataset: Path) -> None:
    """Refuse to use ``loaded`` on ``dataset`` when the run was trained on another dataset or
    split (see :func:`bearing_data.splits.check_fingerprint`)."""
    check_fingerprint(loaded.fingerprint, Path(dataset), f"checkpoint '{loaded.checkpoint}'")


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
    fingerprint = state.get(FINGERPRINT_KEY)
    return LoadedRun(model, cfg, path, dev, fingerprint if isinstance(fingerprint, dict) else None)


def _finite_or_none(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def write_history(run: Path, history: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    """``metrics.csv`` (one row per record, 6 significant digits) and ``metrics.json``
    (summary and history; non-finite numbers as null)."""
    clean = [{k: _finite_or_none(v) for k, v in rec.items()} for rec in history]
    lines = [",".join(_METRIC_COLUMNS)]
    for rec in clean:
        cells = []
        for c in _METRIC_COLUMNS:
            v = rec.get(c, "")
            cells.append(f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else str(v))
        lines.append(",".join("" if c == "nan" else c for c in cells))
    write_atomic(run / "metrics.csv", ("\n".join(lines) + "\n").encode("utf-8"))
    write_atomic(
        run / "metrics.json", json_bytes({"summary": summary, "history": clean}, indent=True)
    )


def plot_history(history: list[dict[str, Any]], path: Path) -> None:
    """Training and validation loss against the step (PNG, matplotlib's Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = [r for r in history if r["kind"] == "train"]
    val = [r for r in history if r["kind"] == "val"]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    try:
        if train:
            ax.plot(
                [r["step"] for r in train], [r["loss"] for r in train], lw=1, label="train loss"
            )
        if val:
            ax.plot(
                [r["step"] for r in val], [r["loss"] for r in val], "o-", lw=1.5, label="val loss"
            )
        ax.set_xlabel("step")
        ax.set_ylabel("weighted Smooth-L1 loss")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
        if val and any(r.get("mle_m") is not None for r in val):
            ax2 = ax.twinx()
            ax2.plot(
                [r["step"] for r in val],
                [r.get("mle_m") or math.nan for r in val],
                "s--",
                color="tab:green",
                lw=1,
                label="val MLE (m)",
            )
            ax2.set_ylabel("val MLE (m)")
            ax2.legend(loc="upper center")
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        write_atomic(path, buf.getvalue())
    finally:
        plt.close(fig)
