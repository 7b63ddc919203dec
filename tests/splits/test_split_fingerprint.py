"""The dataset/split fingerprint: what it hashes, stable across folders, changed by a re-split."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
from pathlib import Path

import pytest

from bearing_data.build import build
from bearing_data.errors import DatasetError
from bearing_data.recipes import parse_recipe
from bearing_data.schemas import validator
from bearing_data.splits import (
    check_fingerprint,
    dataset_fingerprint,
    parse_ratios,
    resplit_command,
    split_dataset,
)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 768 px city, 4 blocks x 4 poses, not yet split."""
    root = tmp_path_factory.mktemp("fp") / "ds"
    recipe = parse_recipe(
        {"name": "fp", "seed": 3, "sampling": {"per_block": 4},
         "cities": [{"id": "f1bc", "synthetic": {"seed": 2, "size": 768}}]},
        root.parent,
    )  # fmt: skip
    build(recipe, root)
    return root


def _copy(src: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "elsewhere" / "copy"
    shutil.copytree(src, dst)
    return dst


def _expected(root: Path) -> str:
    """The fingerprint from the split files (not metadata.csv) and the manifest's recipe."""
    pairs = []
    for name in ("train", "val", "test"):
        with open(root / "splits" / f"{name}.csv", newline="") as fh:
            pairs += [(row["sample_id"], name) for row in csv.DictReader(fh)]
    text = "".join(f"{s},{p}\n" for s, p in sorted(pairs))
    recipe = json.loads((root / "manifest.json").read_text())["recipe"]
    r = hashlib.sha256(
        json.dumps(recipe, sort_keys=True, separators=(",", ":")).encode()
    ).hexdigest()
    s = hashlib.sha256(text.encode()).hexdigest()
    return hashlib.sha256(f"bearing-data-split-fingerprint/1\n{r}\n{s}".encode()).hexdigest()


def test_fingerprint_hashes_recipe_and_split_and_is_path_stable(
    built: Path, tmp_path: Path
) -> None:
    ds = _copy(built, tmp_path)
    with pytest.raises(DatasetError, match="no split column"):
        dataset_fingerprint(ds)
    split_dataset(ds, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=1)
    fp = dataset_fingerprint(ds)
    assert fp is not None and fp.fingerprint == _expected(ds)
    assert fp.counts == {"train": 8, "val": 4, "test": 4}
    assert fp.options == {"strategy": "block", "seed": 1, "ratios": [0.5, 0.25, 0.25]}
    assert list(validator("fingerprint").iter_errors(fp.to_dict())) == []
    moved = tmp_path / "moved"
    shutil.move(ds, moved)
    assert dataset_fingerprint(moved) == fp  # another folder, same fingerprint
    split_dataset(moved, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=1)
    assert dataset_fingerprint(moved) == fp  # the same split again
    split_dataset(moved, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=9)
    other = dataset_fingerprint(moved)
    assert other is not None and other.fingerprint != fp.fingerprint
    assert other.recipe_sha256 == fp.recipe_sha256 and other.split_sha256 != fp.split_sha256


def test_check_names_both_fingerprints_and_the_resplit(built: Path, tmp_path: Path) -> None:
    ds = _copy(built, tmp_path)
    split_dataset(ds, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=1)
    fp = dataset_fingerprint(ds)
    assert fp is not None
    assert check_fingerprint(fp.to_dict(), ds, "run") == fp
    assert check_fingerprint({"fingerprint": None}, ds, "run") == fp  # reference-CSV run
    with pytest.raises(DatasetError, match="records no dataset/split fingerprint"):
        check_fingerprint(None, ds, "old run")
    split_dataset(ds, strategy="random", seed=4)
    with pytest.raises(DatasetError) as err:
        check_fingerprint(fp.to_dict(), ds, "run")
    text = str(err.value)
    now = dataset_fingerprint(ds)
    assert now is not None and fp.short in text and now.short in text
    assert "bearing-data split" in text and "--seed 1" in text and "--strategy block" in text
    assert "\n" not in text


def test_resplit_command_spells_every_option() -> None:
    cmd = resplit_command(
        {"strategy": "region", "seed": 7, "ratios": [0.7, 0.2, 0.1], "cell": 5, "buffer": 2,
         "val_test_buffer": False}, "ds"
    )  # fmt: skip
    assert cmd == (
        "bearing-data split ds --strategy region --seed 7 --cell 5 --buffer 2 "
        "--ratios 0.7,0.2,0.1 --no-val-test-buffer"
    )
    city = resplit_command({"strategy": "city", "seed": 1, "test_city": "a", "val_city": "b"})
    assert city == "bearing-data split DATASET --strategy city --seed 1 --test-city a --val-city b"


def test_not_a_dataset_has_no_fingerprint(tmp_path: Path) -> None:
    csv_file = tmp_path / "metadata.csv"
    csv_file.write_text("target_path\n")
    assert dataset_fingerprint(csv_file) is None
    assert check_fingerprint(None, csv_file, "run") is None
