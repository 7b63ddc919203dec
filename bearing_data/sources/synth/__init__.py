"""Synthetic city generator (ortho RGB + DSM) for cross-view localisation datasets, and the
city's query epochs (the same ground on another date)."""

from .city import SyntheticCity, generate_city
from .epoch import QueryEpoch, generate_query_epoch
from .epoch_spec import DEFAULT_GAP, EpochParams, QueryEpochSpec

__all__ = [
    "DEFAULT_GAP",
    "EpochParams",
    "QueryEpoch",
    "QueryEpochSpec",
    "SyntheticCity",
    "generate_city",
    "generate_query_epoch",
]
