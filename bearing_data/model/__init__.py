"""The reference Bearing-UAV model in PyTorch (paper Sec. 3 and 4.2, CONVENTIONS section 9).

Needs the optional ``model`` extra (``pip install 'bearing-data[model]'``, torch only);
importing this package without torch raises :class:`~bearing_data.errors.MissingDependencyError`.
Nothing else in bearing-data imports torch, and no weights are ever downloaded.

Modules: :mod:`.config` (YAML config), :mod:`.backbones` (vgg16, resnet18, mobilenet_v3_small
with torchvision key names; tiny), :mod:`.modules` (non-local, GLUF, RCE, PSG, cross-attention,
heads), :mod:`.network` (the model), :mod:`.data` (Dataset, block batches), :mod:`.train`,
:mod:`.checkpoints` (the run folder, loading a run), :mod:`.predict`, :mod:`.features` (tile
feature table), :mod:`.localizer` (the evaluator's ``bearing-uav`` localizer and its factory),
:mod:`.info` (size, GFLOPs, step time), :mod:`.commands` (each model command as one call).
"""

from __future__ import annotations

try:
    import torch  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised only without torch
    from bearing_data.errors import MissingDependencyError

    raise MissingDependencyError("torch", "model") from exc

from .backbones import (
    MobileNetV3Small,
    ResNet18,
    TinyCNN,
    VGG16Truncated,
    build_backbone,
    load_backbone_weights,
)
from .checkpoints import LoadedRun, load_run
from .config import (
    BACKBONES,
    Config,
    DataConfig,
    ModelConfig,
    TrainConfig,
    apply_overrides,
    config_from_dict,
    config_to_dict,
    load_config,
    save_config,
)
from .data import BearingDataset, BlockBatchSampler, SampleTable, rotate_batch90
from .features import FeatureTable, compute_features
from .info import ModelInfo, model_info
from .localizer import ModelLocalizer, bearing_uav_localizer, block_tile_ids
from .modules import GLUF, MLP, PSG, RCE, CrossAttention, GlobalPool, NonLocalBlock
from .network import BearingUAV, FusionOutput, build_model
from .predict import dataset_tile_ids, predict_table
from .train import TrainResult, ValMetrics, bearing_loss, train, validate

__all__ = [
    "BACKBONES",
    "GLUF",
    "MLP",
    "PSG",
    "RCE",
    "BearingDataset",
    "BearingUAV",
    "BlockBatchSampler",
    "Config",
    "CrossAttention",
    "DataConfig",
    "FeatureTable",
    "FusionOutput",
    "GlobalPool",
    "LoadedRun",
    "MobileNetV3Small",
    "ModelConfig",
    "ModelInfo",
    "ModelLocalizer",
    "NonLocalBlock",
    "ResNet18",
    "SampleTable",
    "TinyCNN",
    "TrainConfig",
    "TrainResult",
    "VGG16Truncated",
    "ValMetrics",
    "apply_overrides",
    "bearing_loss",
    "bearing_uav_localizer",
    "block_tile_ids",
    "build_backbone",
    "build_model",
    "compute_features",
    "config_from_dict",
    "config_to_dict",
    "dataset_tile_ids",
    "load_backbone_weights",
    "load_config",
    "load_run",
    "model_info",
    "predict_table",
    "rotate_batch90",
    "save_config",
    "train",
    "validate",
]
