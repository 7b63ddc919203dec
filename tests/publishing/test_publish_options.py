"""Publish options: a bad value is one line from the CLI, and the same error for a Python
caller building PublishOptions."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from bearing_data.errors import ParameterError
from bearing_data.publishing import PublishOptions

from .conftest import REPO_ID, invoke, one_line_error

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [(["--format", "zip"], 2, "--format 'zip'"), (["--tiles", "some"], 2, "--tiles 'some'"),
     (["--license", "CC BY"], 2, "--license"), (["--max-shard-mb", "0"], 2, "--max-shard-mb"),
     (["--resume"], 1, "not a complete staging folder"),
     (["--workers", "-1"], 2, "--workers is -1"),
     (["--scheduler", "ray"], 2, "--scheduler is 'ray'"),
     (["--scheduler-address", "tcp://127.0.0.1:1"], 2, "needs --scheduler dask")],
)  # fmt: skip
def test_bad_options(dataset: Path, tmp_path: Path, args: list[str], code: int, text: str) -> None:
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run", *args])
    one_line_error(result, code, text)
    assert not out.exists()


@pytest.mark.parametrize(
    ("kwargs", "text"),
    [({"fmt": "zip"}, "--format 'zip'"), ({"tiles": "some"}, "--tiles 'some'"),
     ({"license": "CC BY"}, "--license"), ({"max_shard_mb": 0}, "--max-shard-mb"),
     ({"max_shard_mb": float("nan")}, "--max-shard-mb"), ({"rows_per_group": 0}, "rows per group"),
     ({"fmt": "imagefolder", "tiles": "embed"}, "--tiles applies to --format parquet only")],
)  # fmt: skip
def test_options_are_checked_in_the_library(kwargs: dict[str, Any], text: str) -> None:
    with pytest.raises(ParameterError, match="^" + re.escape(text)):
        PublishOptions(REPO_ID, **kwargs)
