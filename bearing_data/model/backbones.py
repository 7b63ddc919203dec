"""Backbones written out layer by layer with torchvision's state-dict key names.

torchvision is not a dependency, so the layers are declared here; the module paths match
torchvision's, so an ImageNet checkpoint saved by torchvision (``torch.save(model.state_dict())``)
loads from disk with :func:`load_backbone_weights`. Nothing is ever downloaded.

* ``vgg16`` -- torchvision's ``vgg16().features[:23]`` (cfg D up to the ReLU after conv4_3),
  as the authors' code truncates it: 512 channels at 1/8 resolution. Keys ``features.{i}.*``.
* ``resnet18`` -- conv1 ... layer4 (fc dropped): 512 channels at 1/32. Keys ``conv1``, ``bn1``,
  ``layer1.0.conv1`` ...
* ``mobilenet_v3_small`` -- torchvision's ``features`` (stem, 11 inverted residual blocks, the
  576-channel 1x1 conv): 576 channels at 1/32. Keys ``features.{i}.block.{j}...``.
* ``tiny`` -- a few 3x3 conv + BN + ReLU stages (no pretrained weights), sized for CPU training.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torch import Tensor, nn

from bearing_data.errors import DatasetError, ParameterError

__all__ = [
    "Backbone",
    "MobileNetV3Small",
    "ResNet18",
    "TinyCNN",
    "VGG16Truncated",
    "build_backbone",
    "load_backbone_weights",
]

#: torchvision's VGG cfg "D" (VGG-16): conv widths, "M" for max-pooling.
_VGG16_CFG: tuple[int | str, ...] = (
    64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512, "M",
)  # fmt: skip
#: Modules of ``features`` the reference keeps (``features[:23]``: up to ReLU after conv4_3).
VGG16_KEEP = 23


class Backbone(nn.Module):
    """A feature extractor: ``(N, 3, H, W)`` images to ``(N, out_channels, h, w)`` maps."""

    out_channels: int
    stride: int


class VGG16Truncated(Backbone):
    """torchvision's ``vgg16().features[:23]``; the module is ``features`` like torchvision's."""

    def __init__(self, keep: int = VGG16_KEEP) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for item in _VGG16_CFG:
            if item == "M":
                layers.append(nn.MaxPool2d(kernel_size=2, stride=2))
            else:
                width = int(item)
                layers += [nn.Conv2d(channels, width, kernel_size=3, padding=1), nn.ReLU(True)]
                channels = width
        kept = layers[:keep]
        self.features = nn.Sequential(*kept)
        convs = [m for m in kept if isinstance(m, nn.Conv2d)]
        self.out_channels = convs[-1].out_channels
        self.stride = 2 ** sum(isinstance(m, nn.MaxPool2d) for m in kept)

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.features(x)
        return out


class _BasicBlock(nn.Module):
    """ResNet basic block with torchvision's names (conv1, bn1, conv2, bn2, downsample)."""

    def __init__(self, inplanes: int, planes: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample: nn.Module | None = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(
                nn.Conv2d(inplanes, planes, 1, stride, bias=False), nn.BatchNorm2d(planes)
            )

    def forward(self, x: Tensor) -> Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return torch.relu(out + identity)


class ResNet18(Backbone):
    """torchvision's ``resnet18`` without avgpool and fc (the reference keeps children[:-2])."""

    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = nn.Sequential(_BasicBlock(64, 64), _BasicBlock(64, 64))
        self.layer2 = nn.Sequential(_BasicBlock(64, 128, 2), _BasicBlock(128, 128))
        self.layer3 = nn.Sequential(_BasicBlock(128, 256, 2), _BasicBlock(256, 256))
        self.layer4 = nn.Sequential(_BasicBlock(256, 512, 2), _BasicBlock(512, 512))
        self.out_channels = 512
        self.stride = 32

    def forward(self, x: Tensor) -> Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        out: Tensor = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return out


def _make_divisible(v: float, divisor: int = 8) -> int:
    """torchvision's channel rounding (to a multiple of 8, never more than 10% down)."""
    new_v = max(divisor, int(v + divisor / 2) // divisor * divisor)
    return new_v + divisor if new_v < 0.9 * v else new_v


def _conv_bn_act(
    cin: int,
    cout: int,
    k: int,
    stride: int = 1,
    groups: int = 1,
    act: type[nn.Module] | None = None,
) -> nn.Sequential:
    """torchvision's Conv2dNormActivation: keys ``.0`` (conv, no bias) and ``.1`` (BN)."""
    layers: list[nn.Module] = [
        nn.Conv2d(cin, cout, k, stride, (k - 1) // 2, groups=groups, bias=False),
        nn.BatchNorm2d(cout, eps=0.001, momentum=0.01),
    ]
    if act is not None:
        layers.append(act())
    return nn.Sequential(*layers)


class _SqueezeExcitation(nn.Module):
    """SE with torchvision's names: fc1, fc2 (1x1 convs), ReLU, hard-sigmoid scale."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        squeeze = _make_divisible(channels // 4, 8)
        self.fc1 = nn.Conv2d(channels, squeeze, 1)
        self.fc2 = nn.Conv2d(squeeze, channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        scale = nn.functional.adaptive_avg_pool2d(x, 1)
        scale = self.fc2(torch.relu(self.fc1(scale)))
        return x * nn.functional.hardsigmoid(scale)


class _InvertedResidual(nn.Module):
    """MobileNetV3 block; the layers are ``block.{j}`` as in torchvision."""

    def __init__(
        self, cin: int, k: int, expanded: int, cout: int, se: bool, hs: bool, stride: int
    ) -> None:
        super().__init__()
        act: type[nn.Module] = nn.Hardswish if hs else nn.ReLU
        layers: list[nn.Module] = []
        if expanded != cin:
            layers.append(_conv_bn_act(cin, expanded, 1, act=act))
        layers.append(_conv_bn_act(expanded, expanded, k, stride, groups=expanded, act=act))
        if se:
            layers.append(_SqueezeExcitation(expanded))
        layers.append(_conv_bn_act(expanded, cout, 1))
        self.block = nn.Sequential(*layers)
        self.use_res = stride == 1 and cin == cout

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.block(x)
        return out + x if self.use_res else out


#: torchvision's mobilenet_v3_small setting: (in, kernel, expanded, out, SE, hard-swish, stride).
_MBV3_SMALL: tuple[tuple[int, int, int, int, bool, bool, int], ...] = (
    (16, 3, 16, 16, True, False, 2),
    (16, 3, 72, 24, False, False, 2),
    (24, 3, 88, 24, False, False, 1),
    (24, 5, 96, 40, True, True, 2),
    (40, 5, 240, 40, True, True, 1),
    (40, 5, 240, 40, True, True, 1),
    (40, 5, 120, 48, True, True, 1),
    (48, 5, 144, 48, True, True, 1),
    (48, 5, 288, 96, True, True, 2),
    (96, 5, 576, 96, True, True, 1),
    (96, 5, 576, 96, True, True, 1),
)


class MobileNetV3Small(Backbone):
    """torchvision's ``mobilenet_v3_small().features`` (no avgpool, no classifier)."""

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = [_conv_bn_act(3, 16, 3, 2, act=nn.Hardswish)]
        layers += [_InvertedResidual(*row) for row in _MBV3_SMALL]
        layers.append(_conv_bn_act(96, 576, 1, act=nn.Hardswish))
        self.features = nn.Sequential(*layers)
        self.out_channels = 576
        self.stride = 32

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.features(x)
        return out


class TinyCNN(Backbone):
    """A small CNN: per stage a 3x3 conv (stride 1 or 2), BN and ReLU."""

    def __init__(self, channels: Sequence[int], strides: Sequence[int]) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        cin = 3
        for cout, stride in zip(channels, strides, strict=True):
            layers += [
                nn.Conv2d(cin, cout, 3, stride, 1, bias=False),
                nn.BatchNorm2d(cout),
                nn.ReLU(inplace=True),
            ]
            cin = cout
        self.features = nn.Sequential(*layers)
        self.out_channels = cin
        self.stride = 1
        for s in strides:
            self.stride *= s

    def forward(self, x: Tensor) -> Tensor:
        out: Tensor = self.features(x)
        return out


def build_backbone(
    name: str, tiny_channels: Sequence[int] = (16, 32, 64, 64), tiny_strides: Sequence[int] = ()
) -> Backbone:
    """A backbone by name (randomly initialised; see :func:`load_backbone_weights`)."""
    if name == "vgg16":
        return VGG16Truncated()
    if name == "resnet18":
        return ResNet18()
    if name == "mobilenet_v3_small":
        return MobileNetV3Small()
    if name == "tiny":
        strides = list(tiny_strides) or [2] * len(tiny_channels)
        return TinyCNN(tiny_channels, strides)
    raise ParameterError(
        f"unknown backbone '{name}'", "use vgg16, resnet18, mobilenet_v3_small or tiny"
    )


def _unwrap(state: object) -> dict[str, Tensor]:
    """A state dict from a checkpoint file's content (plain, or under 'state_dict'/'model')."""
    if isinstance(state, Mapping):
        if state and all(isinstance(k, str) and isinstance(v, Tensor) for k, v in state.items()):
            return dict(state)
        for key in ("state_dict", "model"):
            if isinstance(state.get(key), Mapping):
                return _unwrap(state[key])
    raise DatasetError("the weights file holds no state dict of tensors")


def load_backbone_weights(
    backbone: Backbone, source: Path | str | Mapping[str, Tensor]
) -> list[str]:
    """Load a torchvision-format state dict (a file or a mapping) into ``backbone``.

    Keys the backbone does not have (vgg16's later ``features`` and ``classifier``, resnet's
    ``fc``, mobilenet's ``classifier``) are ignored and returned; a missing key or a shape
    mismatch is an error naming it.
    """
    if isinstance(source, Mapping):
        state = _unwrap(source)
    else:
        path = Path(source)
        if not path.is_file():
            raise DatasetError(
                f"backbone weights '{path}' do not exist",
                "give a torchvision state dict (.pth) on disk; nothing is downloaded",
            )
        try:
            loaded = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many kinds for a corrupt file
            raise DatasetError(f"cannot read backbone weights '{path}': {exc}") from exc
        state = _unwrap(loaded)
    state = {k.removeprefix("module."): v for k, v in state.items()}
    own = backbone.state_dict()
    missing = [k for k in own if k not in state]
    if missing:
        raise DatasetError(
            f"backbone weights lack {len(missing)} key(s) the {type(backbone).__name__} needs, "
            f"e.g. '{missing[0]}'",
            "give a torchvision state dict of the same architecture",
        )
    for k, v in own.items():
        if tuple(state[k].shape) != tuple(v.shape):
            raise DatasetError(
                f"backbone weight '{k}' has shape {tuple(state[k].shape)}, "
                f"expected {tuple(v.shape)}"
            )
    backbone.load_state_dict({k: state[k] for k in own}, strict=True)
    return sorted(k for k in state if k not in own)
