"""The staged folder: the same bytes every time and for any number of workers or scheduler,
and a refused or failed staging leaves nothing behind."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from bearing_data import layout
from bearing_data.parallel import Scheduler
from bearing_data.publishing import PublishReport

from .conftest import REPO_ID, digest_tree, invoke, one_line_error, stage

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")


def test_staging_is_deterministic(dataset: Path, hub_a: Path) -> None:
    out = dataset.parent / "hub-b"
    stage(dataset, out)
    assert digest_tree(out) == digest_tree(hub_a)
    assert not list(out.glob(".bearing-staging-*"))


def _schedulers() -> list[Any]:
    kinds: list[Any] = [pytest.param(Scheduler(workers=2), id="workers-2")]
    try:
        import distributed  # noqa: F401
    except ImportError:
        return kinds
    return [*kinds, pytest.param(Scheduler(workers=2, kind="dask"), id="dask")]


@pytest.mark.parametrize("scheduler", _schedulers())
def test_staged_bytes_do_not_depend_on_workers_or_scheduler(
    dataset: Path, hub_small_shards: tuple[Path, PublishReport], scheduler: Scheduler
) -> None:
    """Many shards per split (0.5 MB, 10-row groups): every staged file, the card and the
    staging marker included, is the same bytes as with one worker."""
    ref, ref_report = hub_small_shards
    out = dataset.parent / f"hub-small-{scheduler.kind}-{scheduler.workers}"
    report = stage(dataset, out, max_shard_mb=0.5, rows_per_group=10, scheduler=scheduler)
    assert len(ref_report.files) > 20
    assert digest_tree(out) == digest_tree(ref)
    assert report.parts == ref_report.parts


def test_cli_workers_give_the_same_bytes(dataset: Path, hub_a: Path, tmp_path: Path) -> None:
    out = tmp_path / "hub"
    args = ["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run"]
    result = invoke([*args, "--workers", "2", "--scheduler", "local"])
    assert result.exit_code == 0, result.output
    assert digest_tree(out) == digest_tree(hub_a)


def test_missing_image_mid_staging_leaves_nothing(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "missing"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str)
    (root / meta["sat_path"].iloc[len(meta) // 2]).unlink()
    out = tmp_path / "new" / "hub"
    result = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run", "--force"])
    one_line_error(result, 1, "cannot read")
    assert not (tmp_path / "new").exists()


def test_output_folder_not_empty(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "hub"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run"])
    one_line_error(result, 1, "is not empty")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    inside = invoke(
        ["publish", dataset, "--repo-id", REPO_ID, "--out", dataset / "hub", "--dry-run"]
    )
    one_line_error(inside, 1, "inside the dataset")
    assert not (dataset / "hub").exists()
