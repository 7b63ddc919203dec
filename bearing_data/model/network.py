"""Bearing-UAV: backbone -> GLUF -> RCE / PSG / cross-attention -> position and heading heads.

Images enter as RGB floats in [0, 1], ``(N, 3, S, S)`` with S = ``model.image_size``; the network
normalises them with the ImageNet mean and standard deviation. Outputs are in the label frames
of CONVENTIONS section 3: position (x_norm, y_norm), image frame, units of T/2 from the block
centre; heading (cos theta, sin theta) with theta = (360 - heading_deg) % 360.

Tiles can be passed per sample, ``(B, 4, 3, S, S)``, or once per distinct tile, ``(M, 3, S, S)``
with ``tile_index`` ``(B, 4)`` naming each sample's p1..p4: samples of the same block then
share the tiles' encodings (a training batch of G blocks x S samples encodes 4G tiles, not 4GS).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from bearing_data.geometry import P_SLOT_OFFSETS

from .backbones import build_backbone, load_backbone_weights
from .config import ModelConfig
from .modules import GLUF, MLP, PSG, RCE, CrossAttention, GlobalPool

__all__ = ["IMAGENET_MEAN", "IMAGENET_STD", "BearingUAV", "FusionOutput", "build_model"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class FusionOutput:
    """What the fusion stage and heads produce for a batch of B queries."""

    position: Tensor  # (B, 2)
    heading: Tensor  # (B, 2)
    psg_coord: Tensor | None  # q, (B, 2)
    psg_weights: Tensor | None  # alpha, (B, 4)
    attention: Tensor  # (B, 4)


class BearingUAV(nn.Module):
    """The reference model of paper Sec. 3 (see the module docstring for inputs and outputs)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.backbone = build_backbone(config.backbone, config.tiny_channels, config.tiny_strides)
        kd = config.gluf_dim
        self.pool: nn.Module
        if config.pooling == "gluf":
            self.pool = GLUF(
                self.backbone.out_channels, config.dim, config.clusters, config.nonlocal_block
            )
        else:
            self.pool = GlobalPool(self.backbone.out_channels, kd, config.nonlocal_block)
        self.rce = RCE(config.rce_dims) if config.rce else None
        self.psg = PSG() if config.psg else None
        self.attention = CrossAttention(kd, config.attention_dim, config.cross_attention)
        self.position_head = MLP(config.head_dims)
        self.heading_head = MLP([config.heading_in_dim, *config.head_hidden, 2])
        self.register_buffer(
            "slot_coords", torch.tensor(P_SLOT_OFFSETS, dtype=torch.float32), persistent=False
        )
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        if config.freeze_backbone:
            for p in self.backbone.parameters():
                p.requires_grad_(False)

    @property
    def frozen_backbone(self) -> bool:
        return self.config.freeze_backbone

    def train(self, mode: bool = True) -> BearingUAV:
        """As ``nn.Module.train``; a frozen backbone always stays in eval mode (BN statistics)."""
        super().train(mode)
        if self.frozen_backbone:
            self.backbone.eval()
        return self

    # ------------------------------------------------------------------ stages
    def encode(self, images: Tensor) -> Tensor:
        """GLUF vectors ``(N, K*D)`` of RGB images in [0, 1], ``(N, 3, S, S)``."""
        mean, std = self.get_buffer("mean"), self.get_buffer("std")
        x = (images - mean) / std
        if self.frozen_backbone:
            with torch.no_grad():
                fmap = self.backbone(x)
        else:
            fmap = self.backbone(x)
        out: Tensor = self.pool(fmap)
        return out

    def fuse(self, u: Tensor, tiles: Tensor) -> FusionOutput:
        """Heads' outputs from the UVP vector ``u`` (B, KD) and tile vectors ``tiles``
        (B, 4, KD)."""
        coords = self.get_buffer("slot_coords").to(u.dtype)
        embedded = tiles + self.rce(coords).unsqueeze(0) if self.rce is not None else tiles
        q = alpha = None
        if self.psg is not None:
            source = embedded if self.config.psg_source == "embedded" else tiles
            q, alpha = self.psg(u, source, coords)
        f, attn = self.attention(u, embedded)
        phi = torch.cat([u, f] + ([q] if q is not None else []), dim=1)
        heading_in = phi if self.config.heading_uses_psg or q is None else phi[:, :-2]
        return FusionOutput(
            position=self.position_head(phi),
            heading=self.heading_head(heading_in),
            psg_coord=q,
            psg_weights=alpha,
            attention=attn,
        )

    def forward(
        self, query: Tensor, tiles: Tensor, tile_index: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """Position ``(B, 2)`` and heading ``(B, 2)``.

        ``query`` (B, 3, S, S); ``tiles`` (B, 4, 3, S, S), or (M, 3, S, S) distinct tiles with
        ``tile_index`` (B, 4) of indices into them.
        """
        b = query.shape[0]
        if tile_index is None:
            if tiles.dim() != 5 or tiles.shape[1] != 4:
                raise ValueError("tiles must be (B, 4, 3, S, S) when tile_index is not given")
            flat = tiles.reshape(-1, *tiles.shape[2:])
            index = torch.arange(b * 4, device=query.device).view(b, 4)
        else:
            flat, index = tiles, tile_index
        vectors = self.encode(torch.cat([query, flat], dim=0))
        u, tile_vectors = vectors[:b], vectors[b:]
        out = self.fuse(u, tile_vectors[index])
        return out.position, out.heading


def build_model(config: ModelConfig, *, load_weights: bool = True) -> BearingUAV:
    """A :class:`BearingUAV`; with ``load_weights`` the configured backbone weights are read."""
    model = BearingUAV(config)
    if load_weights and config.backbone_weights:
        load_backbone_weights(model.backbone, config.backbone_weights)
    return model
