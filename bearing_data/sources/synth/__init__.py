"""Synthetic city generator (ortho RGB + DSM) for cross-view localisation datasets, and the
city's query epochs (the same ground on another date).

The names below are imported on first use (PEP 562): a recipe or a build from image files
needs only :mod:`.epoch_spec`, not the generator.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .city import SyntheticCity, generate_city
    from .epoch import QueryEpoch, generate_query_epoch
    from .epoch_spec import DEFAULT_GAP, EpochParams, QueryEpochSpec

#: Public name -> the submodule that defines it.
_HOMES: dict[str, str] = {
    "DEFAULT_GAP": ".epoch_spec",
    "EpochParams": ".epoch_spec",
    "QueryEpoch": ".epoch",
    "QueryEpochSpec": ".epoch_spec",
    "SyntheticCity": ".city",
    "generate_city": ".city",
    "generate_query_epoch": ".epoch",
}

__all__ = [
    "DEFAULT_GAP",
    "EpochParams",
    "QueryEpoch",
    "QueryEpochSpec",
    "SyntheticCity",
    "generate_city",
    "generate_query_epoch",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its submodule on first use."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(home, __name__), name)
    globals()[name] = value
    return value
