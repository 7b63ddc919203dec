"""check_output_path, and the library functions that call it before any work; a full disk
or a refused write inside a staged step."""

from __future__ import annotations

import errno
import hashlib
import os
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from bearing_data.curation import curate_dataset
from bearing_data.errors import DiskFullError, OutputPathError, StorageError
from bearing_data.io import staging
from bearing_data.io.staging import (
    STAGING_PREFIX,
    Stage,
    check_output_path,
    stage_file,
    stage_files,
    staged,
)
from bearing_data.preview import write_uav_sheet
from bearing_data.uav.poses import export_poses
from bearing_data.validation import check_dataset

PROC_OUT = Path("/proc/bearing-data-test")


def test_check_output_path_accepts_and_leaves_nothing(tmp_path: Path) -> None:
    check_output_path(tmp_path / "a" / "b" / "report.json", "--json")
    check_output_path(tmp_path / "c" / "plots", "--plots", folder=True)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("make", "folder", "message"),
    [
        (lambda p: p.mkdir(), False, "--out '{p}' is a folder"),
        (lambda p: p.write_text("x"), True, "--out '{p}' is a file"),
    ],
)
def test_check_output_path_refuses_the_wrong_kind(
    tmp_path: Path, make: Callable[[Path], object], folder: bool, message: str
) -> None:
    target = tmp_path / "target"
    make(target)
    with pytest.raises(OutputPathError, match=re.escape(message.format(p=target))):
        check_output_path(target, "--out", folder=folder)


def test_check_output_path_refuses_unwritable_places(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputPathError, match=r"cannot write --report .*/file' is a file"):
        check_output_path(tmp_path / "file" / "sub" / "r.csv", "--report")
    with pytest.raises(OutputPathError, match=re.escape(f"cannot write --json '{PROC_OUT}")):
        check_output_path(PROC_OUT / "r.json", "--json")
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


def _tree(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


# A Python caller gets the CLI's output-path error, before the dataset is even opened: the
# dataset below does not exist, so any work would have failed with another error.
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda ds, tmp: curate_dataset(ds, min_texture=1.0, report=tmp / "folder"),
            r"--report '.*folder' is a folder",
        ),
        (
            lambda ds, tmp: check_dataset(ds, json_out=PROC_OUT / "report.json"),
            "cannot write --json",
        ),
        (lambda ds, tmp: export_poses(ds, tmp / "folder"), r"--out '.*folder' is a folder"),
        (
            lambda ds, tmp: write_uav_sheet(ds, tmp / "note.txt" / "uav.png"),
            r"cannot write --out .*note\.txt' is a file",
        ),
    ],
    ids=["curate", "validate", "export-poses", "preview-uav"],
)
def test_library_checks_output_before_any_work(
    tmp_path: Path, call: Callable[[Path, Path], object], message: str
) -> None:
    (tmp_path / "folder").mkdir()
    (tmp_path / "note.txt").write_text("x")
    before = _tree(tmp_path)
    with pytest.raises(OutputPathError, match=message):
        call(tmp_path / "no-dataset", tmp_path)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("resume_key", [None, "job-1"])
def test_a_full_disk_in_a_stage_is_named_and_only_a_resumable_stage_is_kept(
    tmp_path: Path, resume_key: str | None
) -> None:
    root = tmp_path / "ds"

    def fill_up() -> None:
        with staged(root, resume_key=resume_key) as stage:
            stage.write_bytes("sat/a.jpg", b"x" * 5000)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(DiskFullError) as info:
        fill_up()
    text = str(info.value)
    assert f"no space left on the device of '{root}'" in text and "5.0 kB written" in text
    stages = list(root.glob(f"{STAGING_PREFIX}*")) if root.exists() else []
    if resume_key is None:
        assert not root.exists(), "a step that does not resume leaves nothing behind"
        assert text.endswith("run the same command again.")
    else:
        assert len(stages) == 1 and (stages[0] / "sat" / "a.jpg").is_file()
        assert text.endswith("run the same command again: it resumes.")


def test_a_refused_write_in_a_stage_names_the_file(tmp_path: Path) -> None:
    target = str(tmp_path / "ds" / "sat" / "a.jpg")

    def refuse() -> None:
        with staged(tmp_path / "ds"):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), target)

    with pytest.raises(StorageError, match=re.escape(f"cannot write '{target}'")):
        refuse()
    assert not (tmp_path / "ds").exists()


def test_stage_files_match_stage_file(tmp_path: Path) -> None:
    # the batched writer: the same files, bytes and records as one stage_file per file
    files = [("sat/a/1.jpg", b"one"), ("sat/a/1.json", b"{}"), ("sat/b//2.jpg", b"two"),
             ("./top.json", b"[]"), ("sat/a/3.jpg", b""), ("q/./c/4.jpg", b"4" * 7000)]  # fmt: skip
    batched, single = tmp_path / "batched", tmp_path / "single"
    records = stage_files(batched, files)
    expected = [stage_file(single, rel, data, atomic=False) for rel, data in files]
    assert records == expected
    for rec, (_, data) in zip(records, files, strict=True):
        assert (batched / rec.path).read_bytes() == data
        assert rec.sha256 == hashlib.sha256(data).hexdigest()
    assert sorted(p.relative_to(batched) for p in batched.rglob("*")) == sorted(
        p.relative_to(single) for p in single.rglob("*")
    )


@pytest.mark.parametrize("resumable", [False, True])
def test_write_parts_stages_what_write_bytes_stages(tmp_path: Path, resumable: bool) -> None:
    parts = [b"sample_id,city_id\n", b"", "a,\u00e9\n".encode(), b"b,c\n" * 5000]
    stages = [Stage(root=tmp_path, path=tmp_path / name, resumable=resumable)
              for name in ("parts", "whole")]  # fmt: skip
    got = stages[0].write_parts("t/./metadata.csv", parts)
    want = stages[1].write_bytes("t/./metadata.csv", b"".join(parts))
    assert got == want and stages[0].records == stages[1].records
    assert (tmp_path / "parts/t/metadata.csv").read_bytes() == b"".join(parts)
    assert sorted(p.name for p in (tmp_path / "parts").rglob("*")) == ["metadata.csv", "t"]
    with pytest.raises(OutputPathError):
        stages[0].write_parts("../out.csv", parts)
    assert not (tmp_path / "out.csv").exists()


def test_stage_files_refuse_paths_that_escape(tmp_path: Path) -> None:
    for rel in ("../out.jpg", "sat/../../out.jpg", "/abs/out.jpg", "sat/.."):
        with pytest.raises(OutputPathError):
            stage_files(tmp_path / "stage", [("sat/a/1.jpg", b"1"), (rel, b"x")])
    assert not (tmp_path / "out.jpg").exists()


def test_stage_files_many_folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(staging, "_OPEN_FOLDERS", 2)  # folders closed and reopened on the way
    files = [(f"d{i % 5}/f{i}.txt", str(i).encode()) for i in range(20)]
    records = stage_files(tmp_path, files)
    assert [r.path for r in records] == [rel for rel, _ in files]
    assert all((tmp_path / rel).read_bytes() == data for rel, data in files)
