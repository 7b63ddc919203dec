"""The dataset and split fingerprint: one hash of what defines a dataset's train/val/test samples.

A model trained on one split and scored on another (re-split with another seed or strategy,
or another build) sees test ground in training; the fingerprint lets every consumer of a
checkpoint notice. It hashes, stably across machines and folders:

- the manifest's ``recipe`` section (the resolved recipe the samples were built from; its
  paths are relative to the recipe file), as canonical JSON (sorted keys, no spaces);
- the ``sample_id -> split`` mapping of ``metadata.csv`` for the three splits (excluded
  samples left out), as sorted ``sample_id,split`` lines.

``fingerprint = sha256("bearing-data-split-fingerprint/1\\n" + recipe_sha256 + "\\n" +
split_sha256)``. Pixel bytes are not hashed (they may differ by a JPEG rounding between
machines and are covered by the manifest's file hashes); the split's options (strategy, seed,
cell, ...) are recorded beside the hash so a refusal can say how to re-split.
"""

from __future__ import annotations

import hashlib
import json
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.errors import DatasetError

__all__ = [
    "FINGERPRINT_FORMAT",
    "SplitFingerprint",
    "check_fingerprint",
    "dataset_fingerprint",
    "resplit_command",
]

FINGERPRINT_FORMAT = "bearing-data-split-fingerprint/1"
#: The manifest ``split`` keys that say how the split was made (recorded, not hashed).
_OPTION_KEYS = ("strategy", "seed", "ratios", "cell", "buffer", "val_test_buffer",
                "test_city", "val_city")  # fmt: skip


def _canonical(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


@dataclass(frozen=True)
class SplitFingerprint:
    """A dataset's fingerprint, its two parts and the split options it was made with."""

    fingerprint: str
    recipe_sha256: str
    split_sha256: str
    counts: dict[str, int]
    options: dict[str, Any]

    @property
    def short(self) -> str:
        """The first 12 hex digits (what messages show)."""
        return self.fingerprint[:12]

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``schemas/fingerprint.schema.json``)."""
        return {
            "format": FINGERPRINT_FORMAT,
            "fingerprint": self.fingerprint,
            "recipe_sha256": self.recipe_sha256,
            "split_sha256": self.split_sha256,
            "counts": dict(self.counts),
            "split_options": dict(self.options),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SplitFingerprint:
        """Read back :meth:`to_dict`."""
        return cls(
            str(data["fingerprint"]),
            str(data["recipe_sha256"]),
            str(data["split_sha256"]),
            {str(k): int(v) for k, v in dict(data.get("counts", {})).items()},
            dict(data.get("split_options", {})),
        )


def dataset_fingerprint(root: Path) -> SplitFingerprint | None:
    """The fingerprint of a bearing-data dataset folder with a split; None for anything else
    (a reference-layout ``metadata.csv``: it has no recipe or sample ids to hash).

    A dataset folder without a split column is an error naming the fix.
    """
    root = Path(root)
    manifest_path = root / layout.MANIFEST
    if not root.is_dir() or not manifest_path.is_file():
        return None
    from bearing_data.io.manifest import read_manifest

    manifest = read_manifest(root)
    meta = root / layout.METADATA
    if not meta.is_file():
        raise DatasetError(f"'{meta}' is missing", "sample the dataset first (bearing-data build)")
    header = pd.read_csv(meta, nrows=0).columns
    if layout.SPLIT_COLUMN not in header:
        raise DatasetError(f"'{root}' has no split column", "run 'bearing-data split' first")
    table = pd.read_csv(
        meta, usecols=["sample_id", layout.SPLIT_COLUMN], dtype=str, keep_default_na=False
    )
    table = table[table[layout.SPLIT_COLUMN].isin(layout.SPLITS)].sort_values(
        "sample_id", kind="stable"
    )
    pairs = zip(table["sample_id"], table[layout.SPLIT_COLUMN], strict=True)
    lines = "".join(f"{s},{p}\n" for s, p in pairs)
    split_sha = hashlib.sha256(lines.encode("utf-8")).hexdigest()
    recipe_sha = hashlib.sha256(_canonical(manifest.get("recipe", {}))).hexdigest()
    digest = hashlib.sha256(f"{FINGERPRINT_FORMAT}\n{recipe_sha}\n{split_sha}".encode()).hexdigest()
    counts = {k: int((table[layout.SPLIT_COLUMN] == k).sum()) for k in layout.SPLITS}
    section = manifest.get("split", {})
    options = {k: section.get(k) for k in _OPTION_KEYS if section.get(k) is not None}
    return SplitFingerprint(digest, recipe_sha, split_sha, counts, options)


def resplit_command(options: dict[str, Any], dataset: Path | str = "DATASET") -> str:
    """The ``bearing-data split`` command that remakes a split with recorded ``options``."""
    parts = ["bearing-data", "split", str(dataset)]
    flags = {"strategy": "--strategy", "seed": "--seed", "cell": "--cell", "buffer": "--buffer",
             "test_city": "--test-city", "val_city": "--val-city"}  # fmt: skip
    for key, flag in flags.items():
        if options.get(key) is not None:
            parts += [flag, str(options[key])]
    if options.get("ratios") is not None and options.get("val_city") is None:
        parts += ["--ratios", ",".join(f"{float(r):g}" for r in options["ratios"])]
    if options.get("val_test_buffer") is False:
        parts.append("--no-val-test-buffer")
    return shlex.join(parts)


def check_fingerprint(
    recorded: dict[str, Any] | None, root: Path, what: str, *, required: bool = True
) -> SplitFingerprint | None:
    """Refuse ``what`` (a checkpoint, a run) whose recorded fingerprint differs from the
    dataset's current one; returns the current one.

    ``recorded`` is a :meth:`SplitFingerprint.to_dict` (its ``fingerprint`` None when the run
    was trained on a reference-layout CSV: nothing to compare, accepted), or None for a
    checkpoint from before fingerprints (refused with the fix when ``required``).
    """
    current = dataset_fingerprint(root)
    if current is None:
        return None
    if recorded is None:
        if not required:
            return current
        raise DatasetError(
            f"{what} records no dataset/split fingerprint (made before bearing-data recorded "
            f"one; the dataset's is {current.short})",
            "retrain it with 'bearing-data train' on this dataset, so that it is checked",
        )
    old = recorded.get("fingerprint")
    if old is None or old == current.fingerprint:
        return current
    opts = dict(recorded.get("split_options") or {})
    same_recipe = recorded.get("recipe_sha256") == current.recipe_sha256
    fix = "retrain on the dataset's current split"
    if same_recipe and opts:
        fix += f", or re-split with the recorded options: {resplit_command(opts, root)}"
    elif not same_recipe:
        fix += " (the dataset was built from another recipe)"
    raise DatasetError(
        f"{what} was trained on dataset/split fingerprint {str(old)[:12]}, but '{root}' now "
        f"has {current.short}",
        fix,
    )
