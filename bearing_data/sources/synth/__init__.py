"""Synthetic city generator (ortho RGB + DSM) for cross-view localisation datasets."""

from .city import SyntheticCity, generate_city

__all__ = ["SyntheticCity", "generate_city"]
