"""environment_error: a full disk or a refused write as one line with the problem and the fix."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

from bearing_data.errors import DiskFullError, StorageError, environment_error


def _os_error(code: int, filename: str | None = None) -> OSError:
    return OSError(code, os.strerror(code), filename)


def test_a_full_disk_says_how_much_is_free_and_that_the_command_resumes(tmp_path: Path) -> None:
    err = environment_error(_os_error(errno.ENOSPC), tmp_path, resumes=True, written=2_500_000)
    assert isinstance(err, DiskFullError) and err.keeps_progress
    text = str(err)
    assert f"no space left on the device of '{tmp_path}'" in text
    free_gb = shutil.disk_usage(tmp_path).free / 1e9
    assert any(f"{free_gb + d:.1f}" in text for d in (-0.1, 0.0, 0.1)), text  # "... GB free"
    assert "2.5 MB written by this step so far" in text
    assert text.endswith("Free space and run the same command again: it resumes.")


def test_a_full_disk_of_a_command_that_does_not_resume_says_run_it_again() -> None:
    text = str(environment_error(_os_error(errno.ENOSPC)))
    assert text == (
        "the disk is full: no space left on the device. Free space and run the same command again."
    )


@pytest.mark.parametrize(
    ("code", "what"),
    [(errno.EACCES, "is not writable"), (errno.EPERM, "is not writable"),
     (errno.EROFS, "is on a read-only file system")],
)  # fmt: skip
def test_a_refused_write_names_the_path_and_the_fix(code: int, what: str, tmp_path: Path) -> None:
    err = environment_error(_os_error(code, "/data/ds/sat/a.jpg"), tmp_path)
    assert isinstance(err, StorageError)
    assert f"cannot write '/data/ds/sat/a.jpg': it {what}" in str(err)
    assert "choose another output folder, then run the same command again" in str(err)


def test_other_os_errors_are_not_translated() -> None:
    assert environment_error(_os_error(errno.ENOENT, "x")) is None
