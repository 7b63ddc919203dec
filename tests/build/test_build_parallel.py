"""Parallel builds give the same bytes: --workers 1, --workers 2, threads in one worker and a
local Dask cluster; the UAV render and deep validation on workers likewise."""

from __future__ import annotations

import shutil
import threading
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bearing_data.cli import app
from bearing_data.parallel import Scheduler

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "recipes" / "demo.yaml"


@pytest.mark.slow
def test_demo_build_bytes_do_not_depend_on_workers_or_scheduler(
    tmp_path: Path, file_hashes: Callable[[Path], dict[str, str]]
) -> None:
    runs = {"w1": ["--workers", "1"], "w2": ["--workers", "2"]}
    try:
        import distributed  # noqa: F401

        runs["dask"] = ["--workers", "2", "--scheduler", "dask"]
    except ImportError:
        pass
    out: dict[str, dict[str, str]] = {}
    for name, opts in runs.items():
        res = CliRunner().invoke(app, ["build", str(DEMO), "--out", str(tmp_path / name), *opts])
        assert res.exit_code == 0, res.output
        out[name] = file_hashes(tmp_path / name)
    ref = out.pop("w1")
    assert len(ref) > 10_000 and any(k.startswith("uav/") for k in ref)
    for name, h in out.items():
        assert h == ref, f"{name} differs in {sorted(k for k in ref if h.get(k) != ref[k])[:5]}"


SMALL = {
    "name": "parallel-test",
    "seed": 5,
    "sampling": {"per_block": 12},
    "cities": [{"id": "p1bc", "synthetic": {"seed": 2, "size": 1024, "gsd": 0.25}}],
    "uav": {"per_block": 3},
}


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-city dataset with UAV views (9 blocks x 12 samples), built in this process."""
    from bearing_data.build import build
    from bearing_data.recipes import parse_recipe

    root = tmp_path_factory.mktemp("parallel") / "ds"
    build(parse_recipe(SMALL, root.parent, source="test"), root)
    return root


def test_render_bytes_do_not_depend_on_workers(
    small_dataset: Path, tmp_path: Path, file_hashes: Callable[[Path], dict[str, str]]
) -> None:
    out = {}
    for workers in (1, 2):
        ds = tmp_path / f"w{workers}"
        shutil.copytree(small_dataset, ds)
        res = CliRunner().invoke(
            app, ["render", str(ds), "--seed-offset", "3", "--workers", str(workers)]
        )
        assert res.exit_code == 0, res.output
        out[workers] = file_hashes(ds)
    assert out[1] == out[2]
    assert out[1] != file_hashes(small_dataset)  # the views were redrawn


def test_sample_bytes_do_not_depend_on_lanes(
    small_dataset: Path,
    tmp_path: Path,
    file_hashes: Callable[[Path], dict[str, str]],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """One worker running two blocks at once on threads writes what one thread writes (the
    UAV views included), and really ran on two threads."""
    from bearing_data.build import sample_dataset, units

    threads: set[str] = set()
    render = units.render_block

    def spy(*args: object, **kwargs: object) -> object:
        threads.add(threading.current_thread().name)
        return render(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(units, "render_block", spy)
    out = {}
    for lanes in (1, 2):
        ds = tmp_path / f"l{lanes}"
        shutil.copytree(small_dataset, ds)
        threads.clear()
        report = sample_dataset(ds, seed=9, scheduler=Scheduler(workers=1, threads=lanes))
        assert report.samples == 9 * 12 and report.cities[0].uav == 9 * 3
        assert len(threads) == lanes
        out[lanes] = file_hashes(ds)
    assert out[1] == out[2]
    assert out[1] != file_hashes(small_dataset)  # new seed, new samples


def test_deep_validation_finds_the_same_on_workers(small_dataset: Path, tmp_path: Path) -> None:
    from bearing_data.validation import check_dataset

    ds = tmp_path / "ds"
    shutil.copytree(small_dataset, ds)
    victim = sorted((ds / "sat").rglob("*.jpg"))[5]
    victim.write_bytes(victim.read_bytes()[:300])  # truncated JPEG
    threaded = check_dataset(ds, deep=True)
    pooled = check_dataset(ds, deep=True, scheduler=Scheduler(workers=2))
    assert not threaded.ok and threaded.to_dict()["checks"] == pooled.to_dict()["checks"]


@pytest.mark.slow
def test_file_city_bytes_do_not_depend_on_workers_or_gdal_threads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Three cities warped from one GeoTIFF (cubic, upsampled): city units in this process
    with GDAL on every core and on one thread, and on two pool workers, give one manifest
    (every file's sha256) and the same manifest bytes."""
    import json

    import yaml

    from bearing_data.build import build_recipe_file, units
    from bearing_data.sources.city import GDAL_THREADS
    from tests.build.test_build_warped import TOKYO, merc_image

    merc_image(tmp_path / "merc.tif")
    cities = [{"id": f"w{i}", "image": "merc.tif", "gsd": 0.25,
               "aoi": {"center": [TOKYO[0] + 0.002 * (i - 1), TOKYO[1]], "size_m": 256}}
              for i in range(3)]  # fmt: skip
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(yaml.safe_dump({"name": "warped", "sampling": {"per_block": 2},
                                      "cities": cities}))  # fmt: skip
    seen: list[str] = []
    ingest = units.ingest_city

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(GDAL_THREADS.get())
        return ingest(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(units, "ingest_city", spy)
    runs = {"all": Scheduler(workers=1), "one": Scheduler(workers=1, threads=1),
            "pool": Scheduler(workers=2)}  # fmt: skip
    manifests = {}
    for name, scheduler in runs.items():
        build_recipe_file(recipe, tmp_path / name, scheduler=scheduler)
        manifests[name] = (tmp_path / name / "manifest.json").read_bytes()
    assert seen == ["ALL_CPUS"] * 3 + ["1"] * 3  # the pool's units ran in its workers
    files = json.loads(manifests["all"])["files"]
    assert len([p for p in files if p.startswith("tiles/")]) == 3 * 16
    assert manifests["one"] == manifests["all"] and manifests["pool"] == manifests["all"]
