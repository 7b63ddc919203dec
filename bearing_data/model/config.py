"""The model's configuration: three frozen dataclasses read from one YAML file and validated.

A config file has the sections ``model`` (architecture), ``data`` (what the loader reads) and
``train`` (optimisation); every key is optional and defaults to the paper's setting (Sec. 4.2,
CONVENTIONS section 9). An unknown key, a value of the wrong type or an impossible combination
is a one-line :class:`~bearing_data.errors.ParameterError` naming the key. This module does
not need torch.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, Union

import yaml

from bearing_data.errors import ParameterError
from bearing_data.io.codecs import write_atomic

__all__ = [
    "BACKBONES",
    "Config",
    "DataConfig",
    "ModelConfig",
    "TrainConfig",
    "apply_overrides",
    "config_from_dict",
    "config_to_dict",
    "load_config",
    "save_config",
]

#: Backbones the model can be built with.
BACKBONES: tuple[str, ...] = ("vgg16", "resnet18", "mobilenet_v3_small", "tiny")

Backbone = Literal["vgg16", "resnet18", "mobilenet_v3_small", "tiny"]
Pooling = Literal["gluf", "gap"]
PsgSource = Literal["embedded", "raw"]
View = Literal["target", "sat", "uav", "query"]
Augment = Literal["none", "gentle"]


@dataclass(frozen=True)
class ModelConfig:
    """Architecture (paper Sec. 3). Widths: K clusters of D dims give GLUF vectors of K*D."""

    backbone: Backbone = "vgg16"
    #: A torchvision-format state dict (.pth) for the backbone, read from disk; never downloaded.
    backbone_weights: str | None = None
    freeze_backbone: bool = True
    #: Channels of the ``tiny`` backbone's stages (each a 3x3 conv, BN, ReLU).
    tiny_channels: list[int] = field(default_factory=lambda: [16, 32, 64, 64])
    #: Strides of the ``tiny`` backbone's stages (same length as tiny_channels).
    tiny_strides: list[int] = field(default_factory=lambda: [2, 2, 2, 1])
    #: Side (px) images are resized to before the backbone.
    image_size: int = 256
    clusters: int = 4
    dim: int = 256
    nonlocal_block: bool = True
    #: ``gluf``: the clustering of Sec. 3.1.1; ``gap``: global average pooling + linear (the
    #: paper's "without GLUF" ablation row).
    pooling: Pooling = "gluf"
    rce: bool = True
    #: Hidden widths of the RCE MLP; input 2 and output K*D are implied ([2, 64, 256, KD]).
    rce_hidden: list[int] = field(default_factory=lambda: [64, 256])
    psg: bool = True
    #: Tile vectors PSG compares with: ``embedded`` (B + E, the paper) or ``raw`` (B, before
    #: RCE, as the authors' code does).
    psg_source: PsgSource = "embedded"
    cross_attention: bool = True
    #: Attention width d = K*D / attention_reduction.
    attention_reduction: int = 1
    #: Hidden widths of both heads; the input (fused width) and output 2 are implied
    #: (the paper's [2050, 1024, 256, 64, 2]).
    head_hidden: list[int] = field(default_factory=lambda: [1024, 256, 64])
    #: Whether the heading head also sees q (the paper: both heads take phi; the authors' code
    #: feeds q to the position head only).
    heading_uses_psg: bool = True

    @property
    def gluf_dim(self) -> int:
        """Width K*D of a GLUF vector."""
        return self.clusters * self.dim

    @property
    def attention_dim(self) -> int:
        """Width d of the cross-attention output f."""
        return self.gluf_dim // self.attention_reduction

    @property
    def fused_dim(self) -> int:
        """Width of phi = concat(u, f, q)."""
        return self.gluf_dim + self.attention_dim + (2 if self.psg else 0)

    @property
    def heading_in_dim(self) -> int:
        """Input width of the heading head."""
        return self.fused_dim - (2 if self.psg and not self.heading_uses_psg else 0)

    @property
    def rce_dims(self) -> list[int]:
        """Every width of the RCE MLP, input and output included."""
        return [2, *self.rce_hidden, self.gluf_dim]

    @property
    def head_dims(self) -> list[int]:
        """Every width of the position head, input and output included."""
        return [self.fused_dim, *self.head_hidden, 2]


@dataclass(frozen=True)
class DataConfig:
    """What the training loader reads from a dataset."""

    #: Query column: ``target`` (target_path), ``sat`` (sat_path), ``uav`` (uav_path) or
    #: ``query`` (query_path: the patch of the city's query epoch).
    view: View = "target"
    #: Use each sample's weather image (``weather_path``, from ``bearing-data augment``) when
    #: it has one (the paper's weather training).
    weather: bool = False
    train_split: str = "train"
    val_split: str = "val"
    #: Decode and resize every image once into memory (uint8) before training.
    preload: bool = True
    #: Samples drawn from each block per batch (>1 lets the batch share tiles: fewer tile
    #: encodings per step).
    samples_per_block: int = 1
    #: Training-time photometric augmentation of every image: ``none`` or ``gentle`` (colour
    #: jitter and noise, in the spirit of the authors' gentle pipeline).
    augment: Augment = "none"
    #: Turn the world of a training batch by 90, 180 or 270 degrees (the tiles rotate and
    #: change slots, the labels follow, the query is unchanged; see rotate_batch90), with
    #: probability rotate90_prob per batch after the warm-up. Off in the paper.
    rotate90: bool = False
    rotate90_prob: float = 0.5
    #: Whether turned batches also train the heading. Off: they train the position only, so
    #: the heading can still use absolute cues of the query (e.g. a city's shadow direction).
    rotate90_heading: bool = False
    workers: int = 0


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation (paper Sec. 4.2): Smooth-L1, 0.8 / 0.2, Adam 5e-5, batch 16, plateau."""

    epochs: int = 100
    batch_size: int = 16
    lr: float = 5.0e-5
    weight_decay: float = 0.0
    #: Weights of the position and heading losses.
    loss_weights: list[float] = field(default_factory=lambda: [0.8, 0.2])
    smooth_l1_beta: float = 1.0
    #: Optimiser steps at the start that use ``warmup_loss_weights`` instead (0: none). A
    #: heading-only warm-up gets the heading head off its plateau (README "Reference model").
    warmup_steps: int = 0
    warmup_loss_weights: list[float] = field(default_factory=lambda: [0.0, 1.0])
    plateau_factor: float = 0.5
    plateau_patience: int = 3
    min_lr: float = 0.0
    #: Anneal the learning rate to 1% of its value along a cosine over this last fraction of
    #: the run (of max_minutes, else of the steps; 0: off, the paper's plateau schedule only).
    anneal_fraction: float = 0.0
    #: Validate every this many steps (0: once per epoch).
    val_every: int = 0
    #: Score validation on at most this many samples (evenly spaced; 0: all).
    val_limit: int = 0
    #: Stop after this many minutes of training (0: no limit), then validate and save.
    max_minutes: float = 0.0
    #: Stop after this many optimiser steps (0: no limit).
    max_steps: int = 0
    log_every: int = 20
    seed: int = 0
    threads: int = 2
    device: str = "cpu"


@dataclass(frozen=True)
class Config:
    """A whole model configuration."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        _validate(self)


# ----------------------------------------------------------------------------- validation
def _fail(key: str, problem: str, fix: str | None = None) -> ParameterError:
    return ParameterError(f"config key '{key}' {problem}", fix)


def _validate(cfg: Config) -> None:
    m, d, t = cfg.model, cfg.data, cfg.train
    positive = {
        "model.image_size": m.image_size,
        "model.clusters": m.clusters,
        "model.dim": m.dim,
        "model.attention_reduction": m.attention_reduction,
        "data.samples_per_block": d.samples_per_block,
        "train.epochs": t.epochs,
        "train.batch_size": t.batch_size,
        "train.log_every": t.log_every,
        "train.threads": t.threads,
    }
    for key, count in positive.items():
        if count < 1:
            raise _fail(key, f"is {count}", "give a whole number of at least 1")
    if m.image_size < 16:
        raise _fail("model.image_size", f"is {m.image_size}", "give at least 16 px")
    if m.gluf_dim % m.attention_reduction:
        raise _fail(
            "model.attention_reduction",
            f"({m.attention_reduction}) does not divide K*D = {m.gluf_dim}",
        )
    for key, widths in (("model.rce_hidden", m.rce_hidden), ("model.head_hidden", m.head_hidden)):
        if any(w < 1 for w in widths):
            raise _fail(key, f"has a width below 1: {widths}")
    if len(m.tiny_channels) != len(m.tiny_strides) or not m.tiny_channels:
        raise _fail(
            "model.tiny_strides",
            f"has {len(m.tiny_strides)} entries, tiny_channels {len(m.tiny_channels)}",
            "give one stride per stage",
        )
    if any(c < 1 for c in m.tiny_channels) or any(s not in (1, 2) for s in m.tiny_strides):
        raise _fail("model.tiny_channels", "needs widths >= 1 and strides of 1 or 2")
    if not 0.0 <= d.rotate90_prob <= 1.0:
        raise _fail("data.rotate90_prob", f"is {d.rotate90_prob}", "give a probability")
    if d.workers < 0:
        raise _fail("data.workers", f"is {d.workers}", "give 0 or more")
    for key, value in (
        ("train.lr", t.lr),
        ("train.plateau_factor", t.plateau_factor),
        ("train.smooth_l1_beta", t.smooth_l1_beta),
    ):
        if not value > 0:
            raise _fail(key, f"is {value}", "give a positive number")
    if not 0.0 <= t.anneal_fraction < 1.0:
        raise _fail("train.anneal_fraction", f"is {t.anneal_fraction}", "give 0 <= f < 1")
    if t.plateau_factor >= 1:
        raise _fail("train.plateau_factor", f"is {t.plateau_factor}", "give a value below 1")
    for key, weights in (
        ("train.loss_weights", t.loss_weights),
        ("train.warmup_loss_weights", t.warmup_loss_weights),
    ):
        if len(weights) != 2 or any(w < 0 for w in weights) or sum(weights) <= 0:
            raise _fail(key, f"is {weights}", "give [position, heading], e.g. [0.8, 0.2]")
    limits: tuple[tuple[str, float], ...] = (
        ("train.weight_decay", t.weight_decay),
        ("train.min_lr", t.min_lr),
        ("train.val_every", t.val_every),
        ("train.val_limit", t.val_limit),
        ("train.max_minutes", t.max_minutes),
        ("train.max_steps", t.max_steps),
        ("train.warmup_steps", t.warmup_steps),
        ("train.plateau_patience", t.plateau_patience),
    )
    for key, limit in limits:
        if limit < 0:
            raise _fail(key, f"is {limit}", "give 0 or more")
    if not (t.device == "cpu" or t.device.startswith("cuda")):
        raise _fail("train.device", f"is '{t.device}'", "use cpu or cuda (cuda:N)")


# ----------------------------------------------------------------------------- coercion
def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is list:
        return f"a list of {_type_name(typing.get_args(tp)[0])}"
    return {int: "a whole number", float: "a number", bool: "true/false", str: "text"}.get(
        tp, "null" if tp is type(None) else str(tp)
    )


def _coerce(key: str, value: Any, tp: Any) -> Any:
    """``value`` as type ``tp``, or a one-line error naming ``key``."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(key, value, arg)
            except ParameterError:
                continue
    elif origin is Literal:
        if value in typing.get_args(tp):
            return value
    elif origin is list:
        (item,) = typing.get_args(tp)
        if isinstance(value, list | tuple):
            return [_coerce(f"{key}[{i}]", v, item) for i, v in enumerate(value)]
    elif tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):  # PyYAML reads 5e-5 (no dot) as text
            try:
                return float(value)
            except ValueError:
                pass
    elif tp is str and isinstance(value, str):
        return value
    raise _fail(key, f"is {value!r}", f"give {_type_name(tp)}")


def _section(cls: type[Any], name: str, raw: Any) -> Any:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise _fail(name, f"is {raw!r}", "give a mapping of keys to values")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise _fail(
            f"{name}.{unknown[0]}", "is unknown", f"allowed keys: {', '.join(sorted(known))}"
        )
    return cls(**{k: _coerce(f"{name}.{k}", v, hints[k]) for k, v in raw.items()})


def config_from_dict(raw: Any) -> Config:
    """A validated :class:`Config` from a mapping of the YAML's shape."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ParameterError("a model config must be a mapping with model, data, train sections")
    unknown = sorted(set(raw) - {"model", "data", "train"})
    if unknown:
        raise _fail(unknown[0], "is unknown", "allowed sections: model, data, train")
    return Config(
        model=_section(ModelConfig, "model", raw.get("model")),
        data=_section(DataConfig, "data", raw.get("data")),
        train=_section(TrainConfig, "train", raw.get("train")),
    )


def config_to_dict(cfg: Config) -> dict[str, Any]:
    """The config as plain data (the YAML's shape)."""
    return dataclasses.asdict(cfg)


def load_config(path: Path | str) -> Config:
    """Read and validate a YAML config file."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"config file '{path}' does not exist", "see recipes/model-*.yaml")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ParameterError(f"config file '{path}' is not valid YAML: {exc}") from exc
    return config_from_dict(raw)


def save_config(cfg: Config, path: Path, extra: dict[str, Any] | None = None) -> None:
    """Write the resolved config as YAML; ``extra`` (e.g. derived widths) is appended as
    comments, so the file loads back with :func:`load_config`."""
    data = config_to_dict(cfg)
    text = yaml.safe_dump(data, sort_keys=False)
    if extra:
        text += "# derived, for reference (not read back):\n"
        text += "".join(f"# {line}\n" for line in yaml.safe_dump(extra).splitlines())
    write_atomic(path, text.encode("utf-8"))


def apply_overrides(cfg: Config, items: list[str]) -> Config:
    """``cfg`` with ``section.key=value`` overrides (values parsed as YAML)."""
    raw = config_to_dict(cfg)
    for item in items:
        key, sep, text = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or section not in raw:
            raise ParameterError(
                f"--set '{item}' is not SECTION.KEY=VALUE", "write it like train.lr=1e-3"
            )
        if name not in raw[section]:
            raise _fail(key, "is unknown", f"allowed keys: {', '.join(sorted(raw[section]))}")
        try:
            raw[section][name] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ParameterError(f"--set '{item}': the value is not valid YAML") from exc
    return config_from_dict(raw)
