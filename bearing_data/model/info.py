"""Efficiency figures of a model (the paper's Table 4 columns).

* parameters (all, trainable);
* on-disk size: the bytes of ``torch.save(model.state_dict())`` (the weights a deployed model
  ships; a run's ``best.pt`` adds only the config);
* GFLOPs per sample counted by ``torch.utils.flop_counter.FlopCounterMode`` (2 per
  multiply-add, convolutions and matrix products): for one navigation step (encode the UVP,
  fuse with four tile vectors from the feature table, both heads) and for a full forward pass
  that also encodes the four tiles;
* single-step inference time: the median wall time of that navigation step, batch 1, after
  warm-up, with ``threads`` CPU threads (or on the GPU with ``device='cuda'``).
"""

from __future__ import annotations

import io
import statistics
import time
from dataclasses import dataclass
from typing import Any

import torch
from torch.utils.flop_counter import FlopCounterMode

from bearing_data.errors import ParameterError

from .checkpoints import resolve_device
from .config import ModelConfig
from .network import BearingUAV, build_model

__all__ = ["MIN_IMAGE_SIZE", "ModelInfo", "model_info"]

#: The smallest input side measured (the smallest ``model.image_size`` a config accepts).
MIN_IMAGE_SIZE = 16


@dataclass(frozen=True)
class ModelInfo:
    """The efficiency report of one model."""

    backbone: str
    image_size: int
    params: int
    trainable_params: int
    size_mb: float
    gflops_step: float
    gflops_forward: float
    step_ms: float
    step_ms_p90: float
    threads: int
    device: str

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _count_flops(fn: Any) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


@torch.no_grad()
def model_info(
    config: ModelConfig,
    *,
    image_size: int = 256,
    repeat: int = 30,
    threads: int = 2,
    device: str = "cpu",
    model: BearingUAV | None = None,
) -> ModelInfo:
    """Measure a model (randomly initialised from ``config`` unless ``model`` is given)."""
    if image_size < MIN_IMAGE_SIZE:
        raise ParameterError(
            f"--image-size {image_size} is too small", f"give at least {MIN_IMAGE_SIZE} px"
        )
    if threads < 1:
        raise ParameterError(f"--threads is {threads}", "give 1 or more")
    dev = resolve_device(device)
    torch.set_num_threads(threads)
    net = model if model is not None else build_model(config, load_weights=False)
    net = net.to(dev).eval()
    params = sum(p.numel() for p in net.parameters())
    trainable = sum(p.numel() for p in net.parameters() if p.requires_grad)
    buf = io.BytesIO()
    torch.save(net.state_dict(), buf)
    size_mb = buf.tell() / 1e6

    query = torch.rand(1, 3, image_size, image_size, device=dev)
    tiles = torch.rand(1, 4, 3, image_size, image_size, device=dev)
    table = torch.nn.functional.normalize(torch.randn(1, 4, config.gluf_dim, device=dev), dim=-1)

    def step() -> None:
        net.fuse(net.encode(query), table)

    flops_step = _count_flops(step)
    flops_forward = _count_flops(lambda: net(query, tiles))
    for _ in range(3):
        step()
    times = []
    for _ in range(max(1, repeat)):
        if dev.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        step()
        if dev.type == "cuda":
            torch.cuda.synchronize()
        times.append((time.perf_counter() - t0) * 1000.0)
    times.sort()
    return ModelInfo(
        backbone=config.backbone,
        image_size=image_size,
        params=params,
        trainable_params=trainable,
        size_mb=size_mb,
        gflops_step=flops_step / 1e9,
        gflops_forward=flops_forward / 1e9,
        step_ms=statistics.median(times),
        step_ms_p90=times[min(len(times) - 1, int(0.9 * len(times)))],
        threads=threads,
        device=str(dev),
    )
