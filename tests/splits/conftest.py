"""Shared by the split tests: a check that no block is split."""

from __future__ import annotations

from collections.abc import Callable

import pandas as pd
import pytest

BlockLabels = Callable[[pd.DataFrame, pd.Series], dict[tuple[str, int, int], str]]


def block_labels(table: pd.DataFrame, labels: pd.Series) -> dict[tuple[str, int, int], str]:
    per_block = labels.groupby([table["city_id"], table["block_x"], table["block_y"]]).unique()
    assert per_block.map(len).eq(1).all(), "a block was split"
    return {(str(k[0]), int(k[1]), int(k[2])): v[0] for k, v in per_block.items()}  # type: ignore[index]


@pytest.fixture(name="block_labels")
def block_labels_fixture() -> BlockLabels:
    """Each block's one label (asserting that no block has two)."""
    return block_labels
