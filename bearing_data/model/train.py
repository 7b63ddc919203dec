"""Training (paper Sec. 4.2): Smooth-L1, weighted position + heading loss, Adam, plateau schedule.

A run writes its folder (config, checkpoints, metric history, loss curve: see
:mod:`.checkpoints`). ``resume=True`` continues from ``last.pt`` (same config; the sampler's
per-epoch order is deterministic, so an interrupted epoch continues where it stopped).
Validation runs every ``train.val_every`` steps (or once per epoch), on at most
``train.val_limit`` evenly spaced samples; the learning-rate plateau schedule and the best
checkpoint follow its loss.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.nn import functional as F  # noqa: N812

from bearing_data import __version__
from bearing_data.errors import ParameterError
from bearing_data.io.codecs import json_bytes, write_atomic
from bearing_data.splits.fingerprint import check_fingerprint

from .checkpoints import (
    FINGERPRINT_FILE,
    FINGERPRINT_KEY,
    check_run_dir,
    plot_history,
    resolve_device,
    run_fingerprint,
    save_checkpoint,
    write_history,
)
from .config import Config, TrainConfig, config_from_dict, config_to_dict, save_config
from .data import Batch, BearingDataset, BlockBatchSampler, SampleTable, rotate_batch90
from .network import BearingUAV, build_model

__all__ = ["TrainResult", "ValMetrics", "bearing_loss", "train", "validate"]


def bearing_loss(
    position: Tensor,
    heading: Tensor,
    position_target: Tensor,
    heading_target: Tensor,
    weights: tuple[float, float] | list[float] = (0.8, 0.2),
    beta: float = 1.0,
) -> tuple[Tensor, Tensor, Tensor]:
    """``w_p L_p + w_h L_h`` with Smooth-L1 (mean over elements); returns (total, L_p, L_h)."""
    lp = F.smooth_l1_loss(position, position_target, beta=beta)
    lh = F.smooth_l1_loss(heading, heading_target, beta=beta)
    return weights[0] * lp + weights[1] * lh, lp, lh


@dataclass
class ValMetrics:
    """Validation loss and the quick metrics (errors in metres where the gsd is known)."""

    loss: float
    loss_pos: float
    loss_head: float
    mle_m: float
    mhe_deg: float
    recall1: float
    n: int

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass
class TrainResult:
    """What a finished (or stopped) run reports."""

    run_dir: Path
    steps: int
    epochs_done: float
    elapsed_s: float
    best_val_loss: float
    best_step: int
    best: dict[str, float]
    history: list[dict[str, Any]] = field(default_factory=list)
    stop_reason: str = "epochs"


def _batches(ds: BearingDataset, batch_size: int) -> list[list[int]]:
    return [list(range(k, min(k + batch_size, len(ds)))) for k in range(0, len(ds), batch_size)]


@torch.no_grad()
def validate(
    model: BearingUAV,
    ds: BearingDataset,
    *,
    batch_size: int,
    weights: tuple[float, float] | list[float],
    beta: float,
    device: torch.device,
) -> ValMetrics:
    """Loss and quick metrics of ``model`` (eval mode) on every sample of ``ds``."""
    was_training = model.training
    model.eval()
    tot = lp_sum = lh_sum = 0.0
    preds, heads = [], []
    for idx in _batches(ds, batch_size):
        b = ds.__getitems__(idx)
        pos, head = model(b["query"].to(device), b["tiles"].to(device), b["tile_index"].to(device))
        loss, lp, lh = bearing_loss(
            pos, head, b["position"].to(device), b["heading"].to(device), weights, beta
        )
        n = len(idx)
        tot, lp_sum, lh_sum = tot + float(loss) * n, lp_sum + float(lp) * n, lh_sum + float(lh) * n
        preds.append(pos.cpu().numpy())
        heads.append(head.cpu().numpy())
    model.train(was_training)
    n = len(ds)
    p = np.concatenate(preds).astype(np.float64)
    h = np.concatenate(heads).astype(np.float64)
    t = ds.table.targets.astype(np.float64)
    err = np.hypot(p[:, 0] - t[:, 0], p[:, 1] - t[:, 1]) * ds.table.metres_per_unit
    ang = np.degrees(np.abs(np.arctan2(h[:, 1], h[:, 0]) - np.arctan2(t[:, 3], t[:, 2])))
    ang = np.minimum(ang % 360.0, 360.0 - ang % 360.0)
    hit = (np.sign(p[:, 0]) == np.sign(t[:, 0])) & (np.sign(p[:, 1]) == np.sign(t[:, 1]))
    return ValMetrics(
        loss=tot / n,
        loss_pos=lp_sum / n,
        loss_head=lh_sum / n,
        mle_m=float(np.mean(err)),
        mhe_deg=float(np.mean(ang)),
        recall1=100.0 * float(np.mean(hit)),
        n=n,
    )


def _gentle(images: Tensor, gen: torch.Generator) -> Tensor:
    """Per-image brightness and contrast jitter (x0.9..1.1) and Gaussian noise (sigma 0.01)."""
    n = images.shape[0]
    bright = 0.9 + 0.2 * torch.rand(n, 1, 1, 1, generator=gen)
    contrast = 0.9 + 0.2 * torch.rand(n, 1, 1, 1, generator=gen)
    mean = images.mean(dim=(1, 2, 3), keepdim=True)
    out = (images - mean) * contrast + mean * bright
    out = out + 0.01 * torch.randn(images.shape, generator=gen)
    return out.clamp_(0.0, 1.0)


def _anneal(
    opt: torch.optim.Optimizer, cfg: TrainConfig, progress: float, base: float | None
) -> float | None:
    """Set the cosine-annealed learning rate for ``progress`` in [0, 1]; returns the rate the
    anneal started from (None before it starts)."""
    start = 1.0 - cfg.anneal_fraction
    if progress < start:
        return base
    if base is None:
        base = float(opt.param_groups[0]["lr"])
    x = min(1.0, (progress - start) / cfg.anneal_fraction)
    lr = base * (0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * x)))
    for group in opt.param_groups:
        group["lr"] = lr
    return base


def train(
    dataset: Path | str,
    config: Config,
    run_dir: Path | str,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[dict[str, Any]], None] | None = None,
    log: Callable[[str], None] | None = None,
    path_root: Path | None = None,
) -> TrainResult:
    """Train a model on ``dataset``'s train split, validating on its val split."""
    run = Path(run_dir)
    check_run_dir(run, resume, overwrite)
    say = log or (lambda _s: None)
    state: dict[str, Any] | None = None
    if resume:
        state = torch.load(run / "last.pt", map_location="cpu", weights_only=False)
        saved = config_from_dict(state["config"])
        if config_to_dict(saved)["model"] != config_to_dict(config)["model"]:
            raise ParameterError(
                "the model section differs from the run's saved config",
                f"resume with --config {run / 'config.yaml'}",
            )
        check_fingerprint(state.get(FINGERPRINT_KEY), Path(dataset), f"run '{run}' (last.pt)")
    fingerprint = run_fingerprint(Path(dataset))
    cfg_m, cfg_d, cfg_t = config.model, config.data, config.train
    torch.set_num_threads(cfg_t.threads)
    torch.manual_seed(cfg_t.seed)
    device = resolve_device(cfg_t.device)

    t_load = time.perf_counter()
    train_table = SampleTable.from_source(
        dataset, cfg_d.train_split, view=cfg_d.view, weather=cfg_d.weather, path_root=path_root
    )
    val_table = SampleTable.from_source(
        dataset, cfg_d.val_split, view=cfg_d.view, path_root=path_root
    ).even_subset(cfg_t.val_limit)
    train_ds = BearingDataset(
        train_table, cfg_m.image_size, preload=cfg_d.preload, threads=cfg_t.threads
    )
    val_ds = BearingDataset(
        val_table, cfg_m.image_size, preload=cfg_d.preload, threads=cfg_t.threads
    )
    say(
        f"data: {len(train_ds)} train / {len(val_ds)} val samples, "
        f"{len(train_table.tile_paths)} train tiles, {cfg_m.image_size} px, loaded in "
        f"{time.perf_counter() - t_load:.1f} s"
    )
    if len(train_ds) < cfg_t.batch_size:
        raise ParameterError(
            f"the train split has {len(train_ds)} samples, fewer than one batch "
            f"({cfg_t.batch_size})",
            "lower train.batch_size",
        )

    model = build_model(cfg_m, load_weights=state is None).to(device)
    if cfg_m.freeze_backbone and not cfg_m.backbone_weights and cfg_m.backbone != "tiny":
        say("note: the backbone is frozen with random weights (no backbone_weights given)")
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=cfg_t.lr, weight_decay=cfg_t.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt, mode="min", factor=cfg_t.plateau_factor, patience=cfg_t.plateau_patience,
        min_lr=cfg_t.min_lr,
    )  # fmt: skip
    sampler = BlockBatchSampler(
        train_table.block_keys, cfg_t.batch_size, cfg_d.samples_per_block, cfg_t.seed
    )
    gen = torch.Generator().manual_seed(cfg_t.seed + 1)
    history: list[dict[str, Any]] = []
    step = epoch = epoch_pos = 0
    elapsed0 = 0.0
    best_loss, best_step, best_metrics = math.inf, -1, {}
    anneal_base: float | None = None
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        step, epoch, epoch_pos = int(state["step"]), int(state["epoch"]), int(state["epoch_pos"])
        elapsed0 = float(state["elapsed_s"])
        best_loss, best_step = float(state["best_val_loss"]), int(state["best_step"])
        best_metrics = dict(state.get("best", {}))
        history = list(state["history"])
        gen.set_state(state["generator"])
        anneal_base = state.get("anneal_base")
        say(f"resumed at step {step} (epoch {epoch + 1}, {elapsed0 / 60:.1f} min trained)")
    run.mkdir(parents=True, exist_ok=True)
    write_atomic(run / FINGERPRINT_FILE, json_bytes(fingerprint, indent=True))
    save_config(
        config,
        run / "config.yaml",
        {"architecture": {"rce_dims": cfg_m.rce_dims, "head_dims": cfg_m.head_dims,
                          "heading_head_dims": [cfg_m.heading_in_dim, *cfg_m.head_hidden, 2]}},
    )  # fmt: skip

    per_epoch = len(sampler)
    total_steps = cfg_t.epochs * per_epoch
    if cfg_t.max_steps:
        total_steps = min(total_steps, cfg_t.max_steps)
    val_every = cfg_t.val_every or per_epoch
    weights, beta = cfg_t.loss_weights, cfg_t.smooth_l1_beta
    t0 = time.perf_counter()

    def elapsed() -> float:
        return elapsed0 + time.perf_counter() - t0

    def progress_of() -> float:
        """How far through its budget the run is (minutes if limited, else steps)."""
        if cfg_t.max_minutes:
            return elapsed() / (cfg_t.max_minutes * 60.0)
        return step / max(total_steps, 1)

    def summary(reason: str) -> dict[str, Any]:
        return {
            "dataset": str(dataset), "steps": step, "epochs": step / per_epoch,
            "elapsed_s": elapsed(),
            "best_val_loss": best_loss if math.isfinite(best_loss) else None,
            "best_step": best_step, "best": best_metrics, "stop_reason": reason,
            "train_samples": len(train_ds), "val_samples": len(val_ds),
            "bearing_data_version": __version__,
            "dataset_fingerprint": fingerprint["fingerprint"],
        }  # fmt: skip

    def checkpoint(reason: str) -> None:
        save_checkpoint(
            run / "last.pt", model, config,
            {"optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "step": step,
             "epoch": epoch, "epoch_pos": epoch_pos, "elapsed_s": elapsed(),
             "best_val_loss": best_loss, "best_step": best_step, "best": best_metrics,
             "history": history, "generator": gen.get_state(), "anneal_base": anneal_base,
             FINGERPRINT_KEY: fingerprint},
        )  # fmt: skip
        write_history(run, history, summary(reason))
        plot_history(history, run / "loss.png")

    def run_validation() -> None:
        nonlocal best_loss, best_step, best_metrics
        vm = validate(
            model, val_ds, batch_size=max(cfg_t.batch_size, 32), weights=weights, beta=beta,
            device=device,
        )  # fmt: skip
        rec = {"kind": "val", "step": step, "epoch": step / per_epoch, "elapsed_s": elapsed(),
               "lr": opt.param_groups[0]["lr"], **vm.to_dict()}  # fmt: skip
        rec.pop("n", None)
        history.append(rec)
        if step > cfg_t.warmup_steps and anneal_base is None:  # not in warm-up or anneal
            sched.step(vm.loss)
        improved = vm.loss < best_loss
        if improved:
            best_loss, best_step, best_metrics = vm.loss, step, vm.to_dict()
            save_checkpoint(
                run / "best.pt", model, config,
                {"step": step, "epoch": epoch, "val": vm.to_dict(), FINGERPRINT_KEY: fingerprint},
            )  # fmt: skip
        say(
            f"val @ step {step}: loss {vm.loss:.4f} (pos {vm.loss_pos:.4f}, head "
            f"{vm.loss_head:.4f}), MLE {vm.mle_m:.2f} m, MHE {vm.mhe_deg:.2f} deg, "
            f"R@1 {vm.recall1:.1f}%" + (" *best*" if improved else "")
        )

    reason = "epochs"
    model.train()
    acc = {"loss": 0.0, "lp": 0.0, "lh": 0.0, "n": 0, "t": time.perf_counter()}
    stop = False
    while epoch < cfg_t.epochs and not stop:
        sampler.set_epoch(epoch)
        batches = list(sampler)
        for bi in range(epoch_pos, len(batches)):
            if step >= total_steps:
                reason, stop = "max_steps", True
                break
            if cfg_t.max_minutes and elapsed() >= cfg_t.max_minutes * 60.0:
                reason, stop = "max_minutes", True
                break
            batch: Batch = train_ds.__getitems__(batches[bi])
            if cfg_t.anneal_fraction:
                anneal_base = _anneal(opt, cfg_t, progress_of(), anneal_base)
            turned = False
            if (
                cfg_d.rotate90
                and step >= cfg_t.warmup_steps  # not during the warm-up
                and float(torch.rand(1, generator=gen)) < cfg_d.rotate90_prob
            ):
                batch = rotate_batch90(batch, 1 + int(torch.randint(3, (1,), generator=gen)))
                turned = True
            query, tiles = batch["query"], batch["tiles"]
            if cfg_d.augment == "gentle":
                query, tiles = _gentle(query, gen), _gentle(tiles, gen)
            pos, head = model(query.to(device), tiles.to(device), batch["tile_index"].to(device))
            w_step = cfg_t.warmup_loss_weights if step < cfg_t.warmup_steps else weights
            if turned and not cfg_d.rotate90_heading:
                w_step = [w_step[0], 0.0]
            loss, lp, lh = bearing_loss(
                pos, head, batch["position"].to(device), batch["heading"].to(device), w_step, beta
            )
            opt.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            opt.step()
            step += 1
            epoch_pos = bi + 1
            n = len(batches[bi])
            acc["loss"] += float(loss.detach()) * n
            acc["lp"] += float(lp.detach()) * n
            acc["lh"] += float(lh.detach()) * n
            acc["n"] += n
            if progress:
                progress({"step": step, "total": total_steps, "epoch": epoch + 1,
                          "loss": float(loss.detach()), "lr": opt.param_groups[0]["lr"],
                          "best": best_loss, "elapsed_s": elapsed()})  # fmt: skip
            if step % cfg_t.log_every == 0:
                dt = time.perf_counter() - acc["t"]
                history.append({
                    "kind": "train", "step": step, "epoch": step / per_epoch,
                    "elapsed_s": elapsed(), "lr": opt.param_groups[0]["lr"],
                    "loss": acc["loss"] / acc["n"], "loss_pos": acc["lp"] / acc["n"],
                    "loss_head": acc["lh"] / acc["n"], "samples_per_s": acc["n"] / max(dt, 1e-9),
                })  # fmt: skip
                acc = {"loss": 0.0, "lp": 0.0, "lh": 0.0, "n": 0, "t": time.perf_counter()}
            if step % val_every == 0:
                run_validation()
                checkpoint("running")
        else:
            epoch += 1
            epoch_pos = 0
    if not history or history[-1]["kind"] != "val" or history[-1]["step"] != step:
        run_validation()
    checkpoint(reason)
    say(f"stopped after {step} steps ({reason}), {elapsed() / 60:.1f} min; best val loss "
        f"{best_loss:.4f} at step {best_step}")  # fmt: skip
    return TrainResult(
        run_dir=run,
        steps=step,
        epochs_done=step / per_epoch,
        elapsed_s=elapsed(),
        best_val_loss=best_loss,
        best_step=best_step,
        best=best_metrics,
        history=history,
        stop_reason=reason,
    )
