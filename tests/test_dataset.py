"""dataset_files: a path a dataset's tables name is refused when it leaves the dataset root."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from bearing_data.dataset import dataset_file, dataset_files
from bearing_data.errors import DatasetError


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """A dataset folder with a file, a link inside it, and links (file, folder) out of it."""
    ds = tmp_path / "ds"
    (ds / "sat").mkdir(parents=True)
    (ds / "sat" / "a.jpg").write_bytes(b"a")
    (tmp_path / "secret.txt").write_bytes(b"s")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "b.jpg").write_bytes(b"b")
    os.symlink(ds / "sat" / "a.jpg", ds / "sat" / "inner.jpg")
    os.symlink(tmp_path / "secret.txt", ds / "sat" / "out.jpg")
    os.symlink(tmp_path / "elsewhere", ds / "linked")
    return ds


def test_paths_inside_the_dataset_are_returned_under_its_root(root: Path) -> None:
    assert dataset_files(root, ["sat/a.jpg", "sat//./inner.jpg"]) == [
        root / "sat" / "a.jpg",
        root / "sat" / "inner.jpg",
    ]
    assert dataset_file(root, "sat/a.jpg").read_bytes() == b"a"


@pytest.mark.parametrize(
    "rel",
    ["sat/out.jpg", "linked/b.jpg", "../secret.txt", "sat/../../secret.txt", "/etc/passwd"],
)
def test_a_path_that_leaves_the_root_is_refused_naming_it_and_the_fix(root: Path, rel: str) -> None:
    with pytest.raises(DatasetError) as info:
        dataset_files(root, ["sat/a.jpg", rel], table="tiles.csv")
    text = str(info.value)
    assert f"the dataset refers to '{rel}', which resolves outside the dataset root" in text
    assert os.path.realpath(root / rel) in text  # where it leads
    assert text.endswith("Copy the file into the dataset or fix the path in tiles.csv.")


def test_an_empty_path_is_refused(root: Path) -> None:
    with pytest.raises(DatasetError, match=r"metadata\.csv has an empty file path"):
        dataset_file(root, "")


def test_a_dataset_reached_through_a_link_is_still_inside(root: Path, tmp_path: Path) -> None:
    alias = tmp_path / "alias"
    os.symlink(root, alias)
    assert dataset_file(alias, "sat/a.jpg") == alias / "sat" / "a.jpg"
    with pytest.raises(DatasetError):
        dataset_file(alias, "sat/out.jpg")
