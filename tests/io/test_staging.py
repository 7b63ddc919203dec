"""check_output_path, and the library functions that call it before any work."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pytest

from bearing_data.curation import curate_dataset
from bearing_data.errors import OutputPathError
from bearing_data.io.staging import check_output_path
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
