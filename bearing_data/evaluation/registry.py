"""The localizer registry: factories by name, entry-point plug-ins, ``module:attribute`` names.

Baselines, the calibration localizer ``oracle+noise`` and any model register a factory by name
with :func:`register_localizer`; packages can also expose factories through the
``bearing_data.localizers`` entry-point group (the reference model's ``bearing-uav`` does),
loaded only when asked for, or be named as ``module:attribute``. A localizer with a
``check_dataset(root)`` method is told the dataset it is made for (``make_localizer(...,
for_dataset=root)``) and may refuse it: the reference model refuses a dataset or split other than
the one it was trained on.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

from bearing_data.errors import ParameterError

from .localizer import Localizer

__all__ = [
    "LOCALIZERS",
    "LocalizerFactory",
    "available_localizers",
    "make_localizer",
    "parse_params",
    "register_localizer",
]


LocalizerFactory = Callable[..., Localizer]

#: Registered localizer factories by name (baselines, ``oracle+noise``, models).
LOCALIZERS: dict[str, LocalizerFactory] = {}
_ENTRY_POINT_GROUP = "bearing_data.localizers"
_loaded_plugins = False


def register_localizer(name: str, factory: LocalizerFactory, *, replace: bool = False) -> None:
    """Register a localizer factory under ``name`` (keyword arguments become its parameters)."""
    if name in LOCALIZERS and not replace and LOCALIZERS[name] is not factory:
        raise ParameterError(f"a localizer named '{name}' is already registered")
    LOCALIZERS[name] = factory


def _entry_point_factory(ep: EntryPoint) -> LocalizerFactory:
    """A factory that imports an entry point's target only when the localizer is made, so a
    plug-in whose dependencies are missing (``bearing-uav`` without torch) fails alone."""

    def factory(**params: Any) -> Localizer:
        target: LocalizerFactory = ep.load()
        return target(**params)

    return factory


def _load_plugins() -> None:
    """Register the built-in baselines and any ``bearing_data.localizers`` entry points."""
    global _loaded_plugins
    if _loaded_plugins:
        return
    _loaded_plugins = True
    importlib.import_module("bearing_data.evaluation.baselines")
    for ep in entry_points(group=_ENTRY_POINT_GROUP):
        if ep.name not in LOCALIZERS:
            LOCALIZERS[ep.name] = _entry_point_factory(ep)


def available_localizers() -> list[str]:
    """Names of every registered localizer."""
    _load_plugins()
    return sorted(LOCALIZERS)


def make_localizer(name: str, for_dataset: Path | None = None, **params: Any) -> Localizer:
    """Instantiate a registered localizer (or ``module:attribute`` factory) with parameters;
    with ``for_dataset``, its ``check_dataset(for_dataset)`` (if it has one) runs first."""
    _load_plugins()
    factory = LOCALIZERS.get(name)
    if factory is None and ":" in name:
        module, _, attr = name.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ParameterError(
                f"cannot load localizer '{name}' ({exc})", "check the module:attribute path"
            ) from exc
    if factory is None:
        raise ParameterError(
            f"unknown localizer '{name}'", f"choose from {', '.join(sorted(LOCALIZERS))}"
        )
    try:
        localizer = factory(**params)
    except TypeError as exc:
        raise ParameterError(
            f"bad parameters for localizer '{name}': {exc}", "see docs/evaluation.md"
        ) from exc
    if not isinstance(localizer, Localizer):
        raise ParameterError(f"'{name}' did not make a Localizer (predict, predict_batch, ...)")
    check = getattr(localizer, "check_dataset", None)
    if for_dataset is not None and callable(check):
        check(Path(for_dataset))
    return localizer


def parse_params(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings as a dict; values become int, float or bool where they parse."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ParameterError(f"--param '{item}' is not KEY=VALUE", "write it like sigma_m=5")
        value: Any = raw
        low = raw.lower()
        if low in ("true", "false"):
            value = low == "true"
        else:
            for cast in (int, float):
                try:
                    value = cast(raw)
                    break
                except ValueError:
                    continue
        out[key.replace("-", "_")] = value
    return out
