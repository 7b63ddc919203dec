"""The pre-flight estimate (bearing_data/estimate.py): within a factor of two of what real
tiny builds, renders, augments and publishes write (files counted and sized on disk after
the fact), grids against GridSpec, JPEG sizes against OpenCV, and the refusal itself."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from bearing_data import estimate as est
from bearing_data.augment import augment_dataset
from bearing_data.build import build_recipe_file, sample_dataset
from bearing_data.errors import TooLargeError
from bearing_data.geometry import GridSpec
from bearing_data.parallel import Scheduler
from bearing_data.recipes import load_recipe
from bearing_data.sources.synth.io import synthetic_city
from bearing_data.uav.dataset import render_dataset

ONE = Scheduler(workers=1)
RECIPE = {
    "name": "estimate-tiny",
    "seed": 3,
    "sampling": {"per_block": 12},
    "cities": [{"id": "e1bc", "synthetic": {"seed": 2, "size": 768}}],
    "uav": {"per_block": 4},
}


def _files(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root`` with its (inode, size): os.walk, independent of the toolkit.
    A file a step writes again gets a new inode (it is moved into place)."""
    out = {}
    for dirpath, _, names in os.walk(root):
        for name in names:
            st = os.stat(os.path.join(dirpath, name))
            out[os.path.join(dirpath, name)] = (st.st_ino, st.st_size)
    return out


def _within(
    estimate: est.Estimate,
    before: dict[str, tuple[int, int]],
    after: dict[str, tuple[int, int]],
) -> None:
    """The estimate's files and bytes are within 0.5-2x of the files the step wrote."""
    changed = {p: s for p, (ino, s) in after.items() if before.get(p, (0, 0))[0] != ino}
    assert changed
    assert 0.5 <= estimate.files / len(changed) <= 2, (estimate.files, len(changed))
    total = sum(changed.values())
    assert 0.5 <= estimate.bytes / total <= 2, (estimate.bytes, total)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, est.Estimate]:
    """A tiny real build and its dry-run estimate (nothing written by the dry run)."""
    folder = tmp_path_factory.mktemp("estimate")
    recipe = folder / "recipe.yaml"
    recipe.write_text(yaml.safe_dump(RECIPE))
    root = folder / "ds"
    dry = build_recipe_file(recipe, root, scheduler=ONE, size_check=est.SizeCheck(dry_run=True))
    assert not root.exists()
    assert dry.estimate is not None and not dry.cities
    build_recipe_file(recipe, root, scheduler=ONE)
    return root, dry.estimate


def test_build_estimate_is_within_a_factor_two_of_the_build(
    tiny: tuple[Path, est.Estimate],
) -> None:
    root, estimate = tiny
    _within(estimate, {}, _files(root))
    assert estimate.memory > est.BASE_MEMORY
    assert estimate.scratch == 768 * 768 * 8  # BGR, mask and float32 DSM in the pixel cache


def test_sample_render_augment_estimates_match_what_they_write(
    tiny: tuple[Path, est.Estimate], tmp_path: Path
) -> None:
    root = tmp_path / "ds"
    shutil.copytree(tiny[0], root)
    dry = sample_dataset(root, per_block=20, scheduler=ONE, size_check=est.SizeCheck(dry_run=True))
    before = _files(root)
    sample_dataset(root, per_block=20, scheduler=ONE)
    assert dry.estimate is not None
    _within(dry.estimate, before, _files(root))

    before = _files(root)
    dry_r = render_dataset(root, scheduler=ONE, size_check=est.SizeCheck(dry_run=True))
    assert _files(root) == before and dry_r.total == 0
    render_dataset(root, scheduler=ONE)
    assert dry_r.estimate is not None
    _within(dry_r.estimate, before, _files(root))

    pytest.importorskip("albumentations")
    before = _files(root)
    dry_a = augment_dataset(root, split="all", size_check=est.SizeCheck(dry_run=True))
    assert _files(root) == before and dry_a.images == 0
    augment_dataset(root, split="all")
    assert dry_a.estimate is not None
    _within(dry_a.estimate, before, _files(root))


def test_publish_estimate_matches_the_staged_folder(
    tiny: tuple[Path, est.Estimate], tmp_path: Path
) -> None:
    pytest.importorskip("pyarrow")
    pytest.importorskip("huggingface_hub")
    from bearing_data.publishing import PublishOptions, publish

    report = publish(tiny[0], PublishOptions("a/b", scheduler=ONE), out=tmp_path / "hub",
                     dry_run=True)  # fmt: skip
    assert report.estimate is not None
    _within(report.estimate, {}, _files(tmp_path / "hub"))


@pytest.mark.parametrize(("size", "tile", "stride"), [(512, 256, 1), (768, 256, 1), (2048, 256, 2),
                                                      (1024, 128, 3), (4096, 256, 1)])  # fmt: skip
def test_city_plan_counts_tiles_and_blocks_like_the_grid(size: int, tile: int, stride: int) -> None:
    grid = GridSpec(size, size, tile, stride)
    plan = est.CityPlan("x", size, size, tile, stride)
    assert plan.tiles == len(grid.tiles())
    assert plan.blocks == len(grid.blocks())


@pytest.mark.parametrize("quality", [75, 90, 95])
def test_jpeg_bytes_within_a_factor_two_of_opencv(quality: int) -> None:
    city = synthetic_city("x", seed=4, size=1024)
    bgr = np.ascontiguousarray(city.rgb[..., ::-1])
    sizes = [
        len(
            cv2.imencode(
                ".jpg", bgr[r : r + 256, c : c + 256], [cv2.IMWRITE_JPEG_QUALITY, quality]
            )[1]
        )
        for r in range(0, 1024, 256)
        for c in range(0, 1024, 256)
    ]
    ratio = est.image_bytes(256 * 256, "jpg", quality) / float(np.mean(sizes))
    assert 0.5 <= ratio <= 2, ratio


def test_file_city_size_from_its_header(
    tmp_path: Path, make_geotiff: Callable[..., object]
) -> None:
    image = tmp_path / "city.tif"
    make_geotiff(image, size=700)
    recipe_path = tmp_path / "r.yaml"
    recipe_path.write_text(yaml.safe_dump({
        "name": "f", "fit": {"fit": "crop"},
        "cities": [{"id": "f1bc", "image": "city.tif"}, {"id": "f2bc", "image": "missing.tif"}],
    }))  # fmt: skip
    plans, unknown = est.recipe_cities(load_recipe(recipe_path))
    assert [(p.city_id, p.width, p.height) for p in plans] == [("f1bc", 512, 512)]
    assert unknown == ["f2bc"]


SMALL = est.Estimate("build", files=10, bytes=5_000_000, memory=1_000_000)


def test_preflight_refuses_what_does_not_fit(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(est, "free_bytes", lambda _p: 4_000_000)
    monkeypatch.setattr(est, "available_memory", lambda: 10**12)
    with pytest.raises(TooLargeError) as info:
        est.preflight(SMALL, tmp_path)
    text = str(info.value)
    assert "10 files, 5.0 MB on disk" in text and "4.0 MB free" in text and "--force-size" in text
    assert "memory available" not in text
    assert not est.preflight(SMALL, tmp_path, staged=2_000_000)  # a resumed run's bytes count
    assert not est.preflight(SMALL, tmp_path, est.SizeCheck(force=True))
    monkeypatch.setattr(est, "free_bytes", lambda _p: 10**12)
    monkeypatch.setattr(est, "available_memory", lambda: 900_000)
    with pytest.raises(TooLargeError, match=r"900\.0 kB of memory available"):
        est.preflight(SMALL, tmp_path)
    monkeypatch.setattr(est, "available_memory", lambda: None)  # unknown: not checked
    assert est.preflight(SMALL, tmp_path, est.SizeCheck(dry_run=True))
    many = est.Estimate("sample", files=est.MAX_FILES + 1, bytes=1, memory=1)
    with pytest.raises(TooLargeError, match="limit of 10,000,000 files"):
        est.preflight(many, tmp_path)


def test_available_memory_reads_meminfo() -> None:
    if not Path("/proc/meminfo").is_file():
        pytest.skip("no /proc/meminfo")
    line = next(x for x in Path("/proc/meminfo").read_text().splitlines() if "MemAvailable" in x)
    expected = int(line.split()[1]) * 1024
    got = est.available_memory()
    assert got is not None and abs(got - expected) < 0.2 * expected


def test_build_of_a_huge_synthetic_city_is_refused_with_nothing_written(tmp_path: Path) -> None:
    recipe = tmp_path / "huge.yaml"
    recipe.write_text(yaml.safe_dump({
        "name": "huge", "cities": [{"id": "h1bc", "synthetic": {"size": 1_000_000}}],
    }))  # fmt: skip
    with pytest.raises(TooLargeError, match="1000000x1000000 px"):
        build_recipe_file(recipe, tmp_path / "out", scheduler=ONE)
    assert not (tmp_path / "out").exists()


def test_a_dask_cluster_s_workers_are_not_counted_in_local_memory() -> None:
    recipe = load_recipe(Path(__file__).resolve().parent.parent / "recipes" / "demo.yaml")
    local = est.estimate_build(recipe, Scheduler(workers=2))
    remote = est.estimate_build(recipe, Scheduler(workers=2, kind="dask", address="tcp://h:1"))
    assert remote.memory <= local.memory - 2 * est.WORKER_MEMORY
    assert (remote.files, remote.bytes) == (local.files, local.bytes)
    assert "Dask cluster at tcp://h:1" in remote.detail


def test_file_city_without_a_crs_is_sized_without_a_warning(tmp_path: Path) -> None:
    """The estimate reads only a header; a missing georeference is the ingest's one-line error,
    not a rasterio warning printed before it."""
    import warnings

    import rasterio

    with rasterio.open(tmp_path / "nocrs.tif", "w", driver="GTiff", width=512, height=512,
                       count=3, dtype="uint8") as ds:  # fmt: skip
        ds.write(np.full((3, 512, 512), 90, np.uint8))
    recipe_path = tmp_path / "r.yaml"
    recipe_path.write_text(
        yaml.safe_dump({"name": "n", "cities": [{"id": "n1", "image": "nocrs.tif"}]})
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plans, unknown = est.recipe_cities(load_recipe(recipe_path))
    assert [(p.city_id, p.width, p.height) for p in plans] == [("n1", 512, 512)]
    assert unknown == []
