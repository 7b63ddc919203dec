"""Interrupted builds resume: SIGKILL at random moments, restart, same bytes as one clean run.

Also: an interrupted commit is finished by the next run, orphans of an unfinished unit are
removed, and a second command on the same output is refused while the first is running.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.errors import OutputPathError
from bearing_data.io import staging as output
from bearing_data.io.journal import Journal, write_unit_files
from bearing_data.io.staging import JOURNAL_DIR, STAGING_PREFIX, finish_interrupted, staged
from bearing_data.parallel import Scheduler
from bearing_data.recipes import load_recipe

RECIPE = {
    "name": "resume-test",
    "seed": 7,
    "sampling": {"per_block": 40},
    "cities": [
        {"id": "r1bc", "synthetic": {"seed": 3, "size": 1024, "gsd": 0.25}},
        {"id": "r2bc", "synthetic": {"seed": 4, "size": 1024, "gsd": 0.25}},
    ],
    "uav": {"per_block": 4},
}
#: 2 cities x (1 city unit + 9 block units).
N_UNITS = 20
BUILD = (
    "import sys; from bearing_data.cli import main; "
    "sys.argv = ['bearing-data', 'build', sys.argv[1], '--out', sys.argv[2], '--workers', '2']; "
    "main()"
)


@pytest.fixture(scope="module")
def recipe_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("recipe") / "resume.yaml"
    p.write_text(yaml.safe_dump(RECIPE))
    return p


@pytest.fixture(scope="module")
def reference(
    recipe_file: Path,
    tmp_path_factory: pytest.TempPathFactory,
    file_hashes: Callable[[Path], dict[str, str]],
) -> dict[str, str]:
    """An uninterrupted build (in this process, one worker)."""
    root = tmp_path_factory.mktemp("ref") / "ds"
    build(load_recipe(recipe_file), root, scheduler=Scheduler(workers=1))
    return file_hashes(root)


def _journaled(root: Path) -> int:
    """Units journaled in the build's stage (-1 while there is no stage yet)."""
    stages = list(root.glob(f"{STAGING_PREFIX}*"))
    return sum(len(list(p.glob(f"{JOURNAL_DIR}/*.json"))) for p in stages) if stages else -1


def _start(recipe_file: Path, root: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-c", BUILD, str(recipe_file), str(root)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # SIGKILL to the whole group: parent and workers, power-loss like
    )


def _kill_when(proc: subprocess.Popen[bytes], root: Path, units: int | None, delay: float) -> bool:
    """SIGKILL the build once ``units`` units are journaled (or after ``delay`` s); False when
    it finished first."""
    t0 = time.monotonic()
    while proc.poll() is None:
        ready = _journaled(root) >= units if units is not None else time.monotonic() - t0 > delay
        if ready:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.01)
    return False


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_gives_identical_bytes(
    recipe_file: Path,
    reference: dict[str, str],
    tmp_path: Path,
    file_hashes: Callable[[Path], dict[str, str]],
) -> None:
    root = tmp_path / "ds"
    rng = np.random.default_rng(2026)
    # Kill points: at a random moment of start-up, once the stage exists, after 1 unit, three
    # random unit counts, and during the last unit; each run resumes the previous one.
    mid = sorted(rng.choice(np.arange(2, N_UNITS - 1), size=3, replace=False).tolist())
    points: list[tuple[int | None, float]] = [(None, float(rng.uniform(0.2, 1.0))), (0, 0.0)]
    points += [(1, 0.0), *((m, 0.0) for m in mid), (N_UNITS - 1, 0.0)]
    killed = 0
    kills: list[tuple[int | None, int]] = []
    for units, delay in points:
        proc = _start(recipe_file, root)
        if _kill_when(proc, root, units, delay):
            killed += 1
            kills.append((units, _journaled(root)))
            if not root.exists():  # killed during start-up: nothing written yet
                continue
            if _complete(root):  # the kill came after the commit, as the process exited
                break
            leftovers = [p.name for p in root.iterdir() if not p.name.startswith(STAGING_PREFIX)]
            # before the commit only the stage exists; a kill inside the commit leaves a
            # marker that the next run completes
            assert not leftovers or _commit_pending(root), leftovers
        else:
            assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
            break
    assert killed >= 5, kills
    if not _complete(root):
        proc = _start(recipe_file, root)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err.decode()
    assert not list(root.glob(f"{STAGING_PREFIX}*")), "the stage must be gone"
    assert file_hashes(root) == reference
    manifest = json.loads((root / "manifest.json").read_text())
    assert set(manifest["files"]) == set(reference) - {"manifest.json"}


def _complete(root: Path) -> bool:
    return (root / "manifest.json").is_file() and not list(root.glob(f"{STAGING_PREFIX}*"))


def _commit_pending(root: Path) -> bool:
    stages = root.glob(f"{STAGING_PREFIX}*")
    return any((p / JOURNAL_DIR / output.COMMIT_MARKER).is_file() for p in stages)


def _stage_with_marker(root: Path, key: str) -> Path:
    """A dataset with stale content and a stage ready to commit (files, marker written)."""
    (root / "sat" / "old").mkdir(parents=True)
    (root / "sat" / "old" / "stale.jpg").write_bytes(b"old")
    (root / "keep.txt").write_text("untouched")
    stage_path = root / output.stage_name(key)
    stage_path.mkdir()
    write_unit_files(stage_path, [(rel, data) for rel, data in COMMIT_FILES.items()])
    (stage_path / "sat" / "empty").mkdir()
    (stage_path / JOURNAL_DIR).mkdir()
    (stage_path / JOURNAL_DIR / output.COMMIT_MARKER).write_text(
        json.dumps({"replace_dirs": ["sat", "uav"]})
    )
    return stage_path


COMMIT_FILES = {
    "manifest.json": b"{}",
    "metadata.csv": b"a,b\n",
    "sat/a/1.jpg": b"1",
    "sat/a/2.jpg": b"2",
    "tiles/t.jpg": b"t",
}


@pytest.mark.parametrize("crash_after", range(4))  # the commit makes 4 moves
def test_a_commit_killed_after_any_move_is_finished_by_the_next_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, crash_after: int
) -> None:
    root = tmp_path / "ds"
    stage_path = _stage_with_marker(root, "build-x")
    real_replace = os.replace
    moves = {"n": 0}

    def crashing_replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if moves["n"] >= crash_after:
            raise RuntimeError("power loss")
        moves["n"] += 1
        real_replace(src, dst)

    monkeypatch.setattr(output.os, "replace", crashing_replace)
    with pytest.raises(RuntimeError):
        output._finish_commit(root, stage_path, ["sat", "uav"])
    monkeypatch.setattr(output.os, "replace", real_replace)
    assert finish_interrupted(root, "build-x")
    assert {rel: (root / rel).read_bytes() for rel in COMMIT_FILES} == COMMIT_FILES
    assert not (root / "sat" / "old").exists() and (root / "keep.txt").read_text() == "untouched"
    assert not stage_path.exists()


def test_commit_crash_leaves_a_stage_that_completes(tmp_path: Path) -> None:
    """Stage files by hand, write the commit marker, move only some files (as a kill in the
    middle of a commit would), then let the next run finish."""
    root = tmp_path / "ds"
    (root / "sat").mkdir(parents=True)
    (root / "sat" / "stale.jpg").write_bytes(b"old")
    stage_path = root / output.stage_name("build-x")
    stage_path.mkdir()
    write_unit_files(stage_path, [("sat/a/1.jpg", b"1"), ("sat/a/2.jpg", b"2"), ("m.json", b"{}")])
    (stage_path / JOURNAL_DIR).mkdir()
    (stage_path / JOURNAL_DIR / output.COMMIT_MARKER).write_text(
        json.dumps({"replace_dirs": ["sat"]})
    )
    os.replace(stage_path / "m.json", root / "m.json")  # moved before the "crash"
    assert finish_interrupted(root, "build-x")
    assert (root / "sat" / "a" / "1.jpg").read_bytes() == b"1"
    assert not (root / "sat" / "stale.jpg").exists()
    assert (root / "m.json").read_bytes() == b"{}"
    assert not stage_path.exists()


def test_resume_removes_orphans_and_keeps_intact_units(tmp_path: Path) -> None:
    stage_path = tmp_path / "stage"
    stage_path.mkdir()
    journal = Journal(stage_path)
    done = write_unit_files(stage_path, [("sat/a/1.jpg", b"one"), ("sat/a/1.json", b"{}")])
    journal.record("sat/a", done, {"rows": [1]})
    write_unit_files(stage_path, [("sat/b/1.jpg", b"half")])  # unit b never recorded
    (stage_path / "sat" / "b" / "2.jpg.part").write_bytes(b"ha")
    bad = write_unit_files(stage_path, [("sat/c/1.jpg", b"ccc")])
    journal.record("sat/c", bad, {})
    (stage_path / "sat" / "c" / "1.jpg").write_bytes(b"cc!")  # damaged after recording
    complete = journal.completed()
    assert set(complete) == {"sat/a"} and complete["sat/a"].payload == {"rows": [1]}
    assert journal.prune(complete.values()) == 3
    left = sorted(
        p.relative_to(stage_path).as_posix() for p in stage_path.rglob("*") if p.is_file()
    )
    assert left == [f"{JOURNAL_DIR}/sat__a.json", "sat/a/1.jpg", "sat/a/1.json"]


def test_a_second_command_on_the_same_output_is_refused(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    with (
        staged(root, resume_key="job-1"),
        pytest.raises(OutputPathError, match="another bearing-data command"),
        staged(root, resume_key="job-1"),
    ):
        pass


def test_a_full_disk_names_the_problem_and_the_same_command_resumes(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    file_hashes: Callable[[Path], dict[str, str]],
) -> None:
    """The disk fills up in the middle of a build (every write after the 40th fails with
    ENOSPC): one line that says so and how to go on; once there is space again, the same
    command resumes from the units it finished and ends with the bytes of a clean build."""
    recipe_file = tmp_path / "small.yaml"
    city = {"id": "d1bc", "synthetic": {"seed": 3, "size": 768, "gsd": 0.25}}
    recipe_file.write_text(yaml.safe_dump({**RECIPE, "sampling": {"per_block": 8},
                                           "cities": [city], "uav": {"per_block": 1}}))  # fmt: skip
    build(load_recipe(recipe_file), tmp_path / "clean", scheduler=Scheduler(workers=1))
    reference = file_hashes(tmp_path / "clean")
    root = tmp_path / "ds"
    args = ["build", str(recipe_file), "--out", str(root), "--workers", "1"]
    real_write = os.write
    writes = {"n": 0}

    def full_disk(fd: int, data: bytes) -> int:
        writes["n"] += 1
        if writes["n"] > 40:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", full_disk)
    result = CliRunner().invoke(app, args)
    monkeypatch.setattr(os, "write", real_write)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1 and len(lines) == 1, result.output
    assert "Traceback" not in result.output and writes["n"] > 40
    assert "the disk is full: no space left on the device" in lines[0], lines[0]
    assert f"'{root}'" in lines[0] and "free there" in lines[0], lines[0]
    assert lines[0].endswith("Free space and run the same command again: it resumes."), lines[0]
    assert _journaled(root) > 0, "the finished units are kept for the resume"
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert not list(root.glob(f"{STAGING_PREFIX}*")), "the stage must be gone"
    assert file_hashes(root) == reference


def _but_the_manifest(hashes: dict[str, str]) -> dict[str, str]:
    """Every file's hash but the manifest's (which records the software versions)."""
    return {k: v for k, v in hashes.items() if k != "manifest.json"}


def _interrupt_after_city_units(
    recipe_file: Path, root: Path, one: Scheduler, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C in the first block unit, once both city units are journaled (one thread: block
    units run after the city units); the patch is undone after."""
    from bearing_data.build import units

    def interrupt(task: object) -> object:
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(units, "run_block_task", interrupt)
        with pytest.raises(KeyboardInterrupt):
            build(load_recipe(recipe_file), root, scheduler=one)
    assert _journaled(root) == 2


def test_city_units_journaled_before_an_interrupt_are_not_ingested_again(
    recipe_file: Path,
    reference: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    file_hashes: Callable[[Path], dict[str, str]],
) -> None:
    """Ctrl-C in the first block unit, once both city units are journaled (one thread: block
    units run after the city units): the same build again ingests no city, takes both from
    the journal, and ends with the bytes of a clean build."""
    from bearing_data.build import units

    root, one = tmp_path / "ds", Scheduler(workers=1, threads=1)
    _interrupt_after_city_units(recipe_file, root, one, monkeypatch)
    ingested: list[str] = []
    run_city = units.run_city_task

    def counted(task: units.CityTask) -> object:
        ingested.append(task.spec.id)
        return run_city(task)

    monkeypatch.setattr(units, "run_city_task", counted)
    report = build(load_recipe(recipe_file), root, scheduler=one)
    assert ingested == [] and report.resumed_units == 2
    assert file_hashes(root) == reference


def test_a_resume_under_other_library_versions_starts_again(
    recipe_file: Path,
    reference: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    file_hashes: Callable[[Path], dict[str, str]],
) -> None:
    """Interrupted once both city units are journaled, then run again after an OpenCV
    "upgrade": the journaled units are not reused (their bytes could be another version's),
    the stale stage is cleared, and the manifest records the versions of the run that wrote
    it."""
    from bearing_data import provenance

    root, one = tmp_path / "ds", Scheduler(workers=1, threads=1)
    _interrupt_after_city_units(recipe_file, root, one, monkeypatch)
    upgraded = {**provenance.software_versions(), "opencv-python-headless": "99.0.0.1"}
    monkeypatch.setattr(provenance, "software_versions", lambda: upgraded)
    report = build(load_recipe(recipe_file), root, scheduler=one)
    assert report.resumed_units == 0
    assert list(root.glob(f"{STAGING_PREFIX}*")) == []
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["software"] == upgraded
    assert _but_the_manifest(file_hashes(root)) == _but_the_manifest(reference)


def test_a_cluster_with_other_versions_keeps_the_interrupted_stage(
    recipe_file: Path,
    reference: dict[str, str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    file_hashes: Callable[[Path], dict[str, str]],
) -> None:
    """This process made to miss pandas (so its key stays the same between runs, while a
    Dask cluster's fresh workers still report pandas): a new build on that cluster is
    refused and leaves nothing; an interrupted build resumed on it is refused before any
    unit runs, and its stage with both journaled city units is kept for the same command."""
    pytest.importorskip("distributed")
    from bearing_data import provenance
    from bearing_data.errors import SoftwareMismatchError

    kept = tuple(group for group in provenance.DISTRIBUTIONS if group != ("pandas",))
    monkeypatch.setattr(provenance, "DISTRIBUTIONS", kept)
    root, one = tmp_path / "ds", Scheduler(workers=1, threads=1)
    _interrupt_after_city_units(recipe_file, root, one, monkeypatch)
    dask = Scheduler(workers=1, kind="dask")
    fresh = tmp_path / "fresh"
    with pytest.raises(SoftwareMismatchError, match="runs pandas"):
        build(load_recipe(recipe_file), fresh, scheduler=dask)
    assert not fresh.exists()  # nothing written: no stage kept, no folder left
    with pytest.raises(SoftwareMismatchError, match="runs pandas"):
        build(load_recipe(recipe_file), root, scheduler=dask)
    assert _journaled(root) == 2
    report = build(load_recipe(recipe_file), root, scheduler=one)
    assert report.resumed_units == 2
    assert _but_the_manifest(file_hashes(root)) == _but_the_manifest(reference)


def test_a_failed_city_unit_on_a_worker_leaves_nothing_behind(tmp_path: Path) -> None:
    """A user error in one city's unit while another city's unit runs on the other worker:
    the build fails with that error, and neither the output folder nor a stage is left (the
    running unit ends before the stage is removed, so it cannot write into a removed one)."""
    from bearing_data.errors import BearingDataError
    from bearing_data.sources.city import write_geotiff
    from bearing_data.sources.synth.io import synthetic_city

    city = synthetic_city("r2bc", seed=4, size=512, gsd=0.25)
    tif = tmp_path / "r2.tif"
    write_geotiff(tif, city.rgb, city.georef, valid=city.valid)
    slow = {"id": "r1bc", "synthetic": {"seed": 3, "size": 2048, "gsd": 0.25}}  # still running
    recipe = {**RECIPE, "cities": [
        slow, {"id": "r2bc", "image": str(tif), "dsm": str(tmp_path / "no.tif")},
    ]}  # fmt: skip
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(recipe))
    root = tmp_path / "out" / "ds"
    with pytest.raises(BearingDataError, match=r"no\.tif"):
        build(load_recipe(path), root, scheduler=Scheduler(workers=2))
    time.sleep(4.0)  # a unit left running would write into the removed stage by now
    assert not (tmp_path / "out").exists()
