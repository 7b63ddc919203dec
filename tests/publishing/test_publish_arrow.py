"""pyarrow is optional: without it, staging is one MissingDependencyError naming the extra."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from bearing_data.errors import MissingDependencyError

from .conftest import stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


def test_missing_optional_dependency(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingDependencyError, match=r"bearing-data\[publish\]"):
        stage(dataset, tmp_path / "hub")
    assert not (tmp_path / "hub").exists()
