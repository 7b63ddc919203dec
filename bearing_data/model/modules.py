"""The submodules of Bearing-UAV (paper Sec. 3, CONVENTIONS section 9).

* :class:`NonLocalBlock` -- embedded-Gaussian non-local block (Wang et al. 2018) with a
  zero-initialised output BN, so it starts as the identity.
* :class:`GLUF` -- channel adapter (1x1 conv + BN to D), non-local block, then clustering with K
  learnable centres a_k: ``w_p = softmax_k(a_k.x_p - ||a_k||)``, ``rho = ReLU(a_k.x_p)``,
  ``d_k = sum_p w rho x_p``, each d_k L2-normalised, concatenated and L2-normalised again.
* :class:`GlobalPool` -- the "without GLUF" ablation: global average pooling, linear to K*D,
  L2-normalised.
* :class:`RCE` -- MLP [2, ..., K*D] with ReLU after every layer, one embedding per tile slot.
* :class:`PSG` -- softmax over the four cosine similarities, weighted mean of the slot
  coordinates.
* :class:`CrossAttention` -- single-query scaled dot-product attention from the UVP's GLUF
  vector over the four tiles.
* :class:`MLP` -- the regression heads (ReLU between layers, linear output).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torch.nn import functional as F  # noqa: N812

__all__ = ["GLUF", "MLP", "PSG", "RCE", "CrossAttention", "GlobalPool", "NonLocalBlock"]


class NonLocalBlock(nn.Module):
    """Embedded-Gaussian non-local block: ``z = x + BN(W softmax(theta(x)^T phi(x)) g(x))``."""

    def __init__(self, channels: int, inner: int | None = None) -> None:
        super().__init__()
        inner = inner or max(1, channels // 2)
        self.theta = nn.Conv2d(channels, inner, 1)
        self.phi = nn.Conv2d(channels, inner, 1)
        self.g = nn.Conv2d(channels, inner, 1)
        bn = nn.BatchNorm2d(channels)
        nn.init.zeros_(bn.weight)  # starts as the identity
        nn.init.zeros_(bn.bias)
        self.out = nn.Sequential(nn.Conv2d(inner, channels, 1), bn)

    def forward(self, x: Tensor) -> Tensor:
        n, _, h, w = x.shape
        q = self.theta(x).flatten(2).transpose(1, 2)  # (N, HW, C')
        k = self.phi(x).flatten(2)  # (N, C', HW)
        v = self.g(x).flatten(2).transpose(1, 2)  # (N, HW, C')
        attn = torch.softmax(q @ k, dim=-1)
        y = (attn @ v).transpose(1, 2).reshape(n, -1, h, w)
        out: Tensor = x + self.out(y)
        return out


class GLUF(nn.Module):
    """Global-Local Unity Feature: feature map to one L2-normalised vector of K*D."""

    def __init__(
        self, in_channels: int, dim: int, clusters: int, nonlocal_block: bool = True
    ) -> None:
        super().__init__()
        self.dim = dim
        self.clusters = clusters
        self.adapt = nn.Sequential(nn.Conv2d(in_channels, dim, 1, bias=False), nn.BatchNorm2d(dim))
        self.nonlocal_block: nn.Module = NonLocalBlock(dim) if nonlocal_block else nn.Identity()
        self.centers = nn.Parameter(torch.randn(clusters, dim) / math.sqrt(dim))

    def cluster(self, x: Tensor) -> Tensor:
        """Descriptor sites ``(N, D, H, W)`` to the GLUF vector ``(N, K*D)`` (the formulas)."""
        sites = x.flatten(2)  # (N, D, P)
        dots = torch.einsum("kd,ndp->nkp", self.centers, sites)  # a_k . x_p
        weights = torch.softmax(dots - self.centers.norm(dim=1)[None, :, None], dim=1)
        rho = torch.relu(dots)
        d = torch.einsum("nkp,ndp->nkd", weights * rho, sites)  # sum_p w rho x_p
        d = F.normalize(d, dim=2)
        return F.normalize(d.flatten(1), dim=1)

    def forward(self, feature_map: Tensor) -> Tensor:
        return self.cluster(self.nonlocal_block(self.adapt(feature_map)))


class GlobalPool(nn.Module):
    """Ablation without GLUF clustering: average pooling, linear to K*D, L2-normalised."""

    def __init__(self, in_channels: int, out_dim: int, nonlocal_block: bool = True) -> None:
        super().__init__()
        self.nonlocal_block: nn.Module = (
            NonLocalBlock(in_channels) if nonlocal_block else nn.Identity()
        )
        self.proj = nn.Linear(in_channels, out_dim)

    def forward(self, feature_map: Tensor) -> Tensor:
        pooled = self.nonlocal_block(feature_map).mean(dim=(2, 3))
        return F.normalize(self.proj(pooled), dim=1)


class MLP(nn.Module):
    """Linear layers through ``dims``; ReLU after each but the last unless ``final_relu``."""

    def __init__(self, dims: Sequence[int], final_relu: bool = False) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(itertools.pairwise(dims)):
            layers.append(nn.Linear(a, b))
            if final_relu or i < len(dims) - 2:
                layers.append(nn.ReLU(inplace=True))
        self.layers = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.layers(x)
        return out


class RCE(nn.Module):
    """Relative Coordinate Encoder: each slot's coordinate c_j to an embedding e_j of K*D."""

    def __init__(self, dims: Sequence[int]) -> None:
        super().__init__()
        self.mlp = MLP(dims, final_relu=True)  # sigma on every layer, e_j = y^(L)

    def forward(self, coords: Tensor) -> Tensor:
        out: Tensor = self.mlp(coords)
        return out


class PSG(nn.Module):
    """Patch Similarity-Guided coordinate: ``q = sum_j softmax_j(cos(u, b_j)) c_j``."""

    def forward(self, u: Tensor, tiles: Tensor, coords: Tensor) -> tuple[Tensor, Tensor]:
        """``u`` (B, KD), ``tiles`` (B, 4, KD), ``coords`` (4, 2): q (B, 2) and alpha (B, 4)."""
        sim = F.cosine_similarity(u.unsqueeze(1), tiles, dim=-1)  # (B, 4)
        alpha = torch.softmax(sim, dim=1)
        return alpha @ coords, alpha


class CrossAttention(nn.Module):
    """Single-query scaled dot-product attention: ``softmax(Q K^T / sqrt(d)) V``.

    With ``enabled=False`` (the ablation) the weights are fixed at 1/4: f is the mean of the
    value projections, so tile content still reaches the heads but not through attention.
    """

    def __init__(self, in_dim: int, dim: int, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = enabled
        self.q_proj = nn.Linear(in_dim, dim) if enabled else None
        self.k_proj = nn.Linear(in_dim, dim) if enabled else None
        self.v_proj = nn.Linear(in_dim, dim)
        self.scale = 1.0 / math.sqrt(dim)

    def forward(self, u: Tensor, tiles: Tensor) -> tuple[Tensor, Tensor]:
        """``u`` (B, KD), ``tiles`` (B, 4, KD): f (B, d) and the attention weights (B, 4)."""
        v = self.v_proj(tiles)  # (B, 4, d)
        if self.q_proj is None or self.k_proj is None:
            weights = torch.full(v.shape[:2], 1.0 / v.shape[1], dtype=v.dtype, device=v.device)
        else:
            q = self.q_proj(u).unsqueeze(1)  # (B, 1, d)
            k = self.k_proj(tiles)  # (B, 4, d)
            weights = torch.softmax((q @ k.transpose(1, 2)).squeeze(1) * self.scale, dim=1)
        f = (weights.unsqueeze(1) @ v).squeeze(1)
        return f, weights
