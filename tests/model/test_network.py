"""The architecture: output shapes for every backbone and ablation switch, the GLUF and PSG
formulas against hand computations, and torchvision-compatible backbone state dicts."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from bearing_data.errors import DatasetError  # noqa: E402
from bearing_data.model import (  # noqa: E402
    GLUF,
    PSG,
    BearingUAV,
    CrossAttention,
    build_backbone,
    build_model,
    config_from_dict,
    load_backbone_weights,
)

torch.set_num_threads(2)


def model_of(cfg: dict[str, Any], **model: Any) -> BearingUAV:
    raw = {k: dict(v) for k, v in cfg.items()}
    raw["model"].update(model)
    return build_model(config_from_dict(raw).model)


@pytest.mark.parametrize(
    ("backbone", "channels", "stride"),
    [("vgg16", 512, 8), ("resnet18", 512, 32), ("mobilenet_v3_small", 576, 32), ("tiny", 16, 4)],
)
def test_backbone_shapes(backbone: str, channels: int, stride: int) -> None:
    net = build_backbone(backbone, (8, 16), (2, 2)).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, 64, 64))
    assert out.shape == (1, channels, 64 // stride, 64 // stride)
    assert (net.out_channels, net.stride) == (channels, stride)


@pytest.mark.parametrize("backbone", ["vgg16", "resnet18", "mobilenet_v3_small", "tiny"])
def test_model_output_shapes_every_backbone(backbone: str, tiny_config: dict[str, Any]) -> None:
    net = model_of(tiny_config, backbone=backbone).eval()
    q, tiles = torch.rand(2, 3, 32, 32), torch.rand(2, 4, 3, 32, 32)
    with torch.no_grad():
        pos, head = net(q, tiles)
        u = net.encode(q)
    assert pos.shape == (2, 2) and head.shape == (2, 2)
    assert u.shape == (2, 2 * 16)


@pytest.mark.parametrize(
    "switch",
    [
        {"rce": False},
        {"psg": False},
        {"cross_attention": False},
        {"rce": False, "psg": False, "cross_attention": False},
        {"pooling": "gap"},
        {"nonlocal_block": False},
        {"psg_source": "raw"},
        {"heading_uses_psg": False},
        {"attention_reduction": 2},
    ],
)
def test_ablation_switches_keep_output_shapes(
    switch: dict[str, Any], tiny_config: dict[str, Any]
) -> None:
    net = model_of(tiny_config, **switch).eval()
    cfg = net.config
    assert net.position_head.layers[0].in_features == cfg.fused_dim
    assert cfg.fused_dim == cfg.gluf_dim + cfg.attention_dim + (2 if cfg.psg else 0)
    with torch.no_grad():
        out = net.fuse(net.encode(torch.rand(3, 3, 32, 32)), torch.rand(3, 4, cfg.gluf_dim))
    assert out.position.shape == (3, 2) and out.heading.shape == (3, 2)
    assert (out.psg_coord is None) == (not cfg.psg)
    assert out.attention.shape == (3, 4)
    if not cfg.cross_attention:
        assert torch.allclose(out.attention, torch.full((3, 4), 0.25))
    assert (net.rce is None) == (not cfg.rce)


def test_paper_widths() -> None:
    cfg = config_from_dict({}).model  # every default is the paper's
    assert cfg.rce_dims == [2, 64, 256, 1024]
    assert cfg.head_dims == [2050, 1024, 256, 64, 2]
    assert (cfg.backbone, cfg.clusters, cfg.dim, cfg.freeze_backbone) == ("vgg16", 4, 256, True)


def test_shared_tiles_equal_per_sample_tiles(tiny_config: dict[str, Any]) -> None:
    net = model_of(tiny_config).eval()
    distinct = torch.rand(5, 3, 32, 32)
    index = torch.tensor([[0, 1, 2, 3], [1, 4, 3, 0]])
    q = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        a = net(q, distinct, index)
        b = net(q, distinct[index])
    assert torch.allclose(a[0], b[0], atol=1e-5) and torch.allclose(a[1], b[1], atol=1e-5)


def test_gluf_vector_is_l2_normalised_and_follows_the_formulas() -> None:
    torch.manual_seed(0)
    gluf = GLUF(in_channels=6, dim=5, clusters=3).eval()
    x = torch.randn(2, 5, 4, 3)  # descriptor sites after the non-local block
    u = gluf.cluster(x)
    assert u.shape == (2, 15)
    assert torch.allclose(u.norm(dim=1), torch.ones(2), atol=1e-6)
    a = gluf.centers.detach().numpy().astype(np.float64)
    for n in range(2):
        sites = x[n].reshape(5, -1).T.numpy().astype(np.float64)  # (P, D)
        d = np.zeros((3, 5))
        for p in sites:
            logits = np.array([a[k] @ p - np.linalg.norm(a[k]) for k in range(3)])
            w = np.exp(logits - logits.max())
            w /= w.sum()
            for k in range(3):
                d[k] += w[k] * max(0.0, a[k] @ p) * p
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        expect = d.ravel() / np.linalg.norm(d.ravel())
        assert np.allclose(u[n].detach().numpy(), expect, atol=1e-5)
    full = gluf(torch.randn(2, 6, 4, 4))
    assert torch.allclose(full.norm(dim=1), torch.ones(2), atol=1e-6)


def test_psg_equals_hand_computed_weighted_coordinate() -> None:
    u = torch.tensor([[1.0, 0.0, 0.0]])
    tiles = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]])
    coords = torch.tensor([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
    q, alpha = PSG()(u, tiles, coords)
    cos = [1.0, 0.0, 1 / math.sqrt(2), -1.0]
    w = np.exp(cos) / np.exp(cos).sum()
    expect = (w[:, None] * coords.numpy()).sum(axis=0)
    assert np.allclose(alpha.numpy()[0], w, atol=1e-6)
    assert np.allclose(q.numpy()[0], expect, atol=1e-6)
    assert np.allclose(expect, [-0.5526, -0.2163], atol=1e-4)  # worked by hand


def test_cross_attention_is_scaled_dot_product() -> None:
    torch.manual_seed(1)
    ca = CrossAttention(6, 4)
    u, tiles = torch.randn(2, 6), torch.randn(2, 4, 6)
    f, w = ca(u, tiles)
    q, k, v = ca.q_proj(u), ca.k_proj(tiles), ca.v_proj(tiles)
    att = torch.softmax(torch.einsum("bd,bjd->bj", q, k) / 2.0, dim=1)
    assert torch.allclose(w, att, atol=1e-6)
    assert torch.allclose(f, torch.einsum("bj,bjd->bd", att, v), atol=1e-6)


# torchvision's published parameter counts, minus the parts the reference drops.
@pytest.mark.parametrize(
    ("backbone", "params"),
    [
        ("vgg16", 138_357_544 - 123_642_856 - 3 * 2_359_808),  # features[:23]
        ("resnet18", 11_689_512 - 513_000),  # without fc
        ("mobilenet_v3_small", 2_542_856 - 1_615_848),  # without classifier
    ],
)
def test_backbones_have_torchvision_parameter_counts(backbone: str, params: int) -> None:
    assert sum(p.numel() for p in build_backbone(backbone).parameters()) == params


def _torchvision_vgg16_state() -> dict[str, Any]:
    """A random state dict with torchvision's vgg16 key names and shapes (all 13 convs and
    the classifier)."""
    g = torch.Generator().manual_seed(3)
    state: dict[str, Any] = {}
    widths = [64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512]
    index, cin = 0, 3
    for w in widths:
        if w == "M":
            index += 1
            continue
        state[f"features.{index}.weight"] = torch.randn(w, cin, 3, 3, generator=g)
        state[f"features.{index}.bias"] = torch.randn(w, generator=g)
        index, cin = index + 2, w
    for i in (0, 3, 6):  # ignored on load, so small stand-ins of the (4096, 25088) ... layers
        state[f"classifier.{i}.weight"] = torch.zeros(2, 2)
        state[f"classifier.{i}.bias"] = torch.zeros(2)
    return state


def test_torchvision_vgg16_state_dict_sets_the_weights(tmp_path: Path) -> None:
    state = _torchvision_vgg16_state()
    path = tmp_path / "vgg16.pth"
    torch.save(state, path)
    model = build_model(config_from_dict({"model": {"backbone_weights": str(path)}}).model)
    own = model.backbone.state_dict()
    assert sorted(own) == sorted(k for k in state if k.startswith("features.") and
                                 int(k.split(".")[1]) < 23)  # fmt: skip
    for k, v in own.items():
        assert torch.equal(v, state[k]), k
    assert not any(p.requires_grad for p in model.backbone.parameters())  # frozen by default
    ignored = load_backbone_weights(build_backbone("vgg16"), state)
    assert "features.24.weight" in ignored and "classifier.6.bias" in ignored


def test_bad_backbone_weights_are_one_line_errors(tmp_path: Path) -> None:
    state = _torchvision_vgg16_state()
    del state["features.21.weight"]
    with pytest.raises(DatasetError, match=r"lack 1 key.*features\.21\.weight"):
        load_backbone_weights(build_backbone("vgg16"), state)
    state = _torchvision_vgg16_state()
    state["features.0.weight"] = torch.zeros(64, 3, 5, 5)
    with pytest.raises(DatasetError, match="shape"):
        load_backbone_weights(build_backbone("vgg16"), state)
    with pytest.raises(DatasetError, match="do not exist"):
        load_backbone_weights(build_backbone("vgg16"), tmp_path / "missing.pth")


def test_resnet18_and_mobilenet_load_their_own_state_dicts() -> None:
    for name, extra in (("resnet18", "fc.weight"), ("mobilenet_v3_small", "classifier.0.weight")):
        src = build_backbone(name)
        state = {k: torch.randn_like(v.float()).to(v.dtype) for k, v in src.state_dict().items()}
        state[extra] = torch.zeros(3)
        dst = build_backbone(name)
        assert load_backbone_weights(dst, state) == [extra]
        assert all(torch.equal(dst.state_dict()[k], state[k]) for k in dst.state_dict())
    keys = build_backbone("mobilenet_v3_small").state_dict()
    assert "features.1.block.1.fc1.weight" in keys and "features.12.1.running_var" in keys
    assert "layer4.0.downsample.1.weight" in build_backbone("resnet18").state_dict()


def test_frozen_backbone_stays_in_eval_mode(tiny_config: dict[str, Any]) -> None:
    net = model_of(tiny_config, backbone="resnet18", freeze_backbone=True).train()
    assert not net.backbone.training and net.pool.training
