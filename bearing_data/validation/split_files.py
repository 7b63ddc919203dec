"""``splits/{train,val,test}.csv``: disjoint, complete, and as ``metadata.csv`` says."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from bearing_data import layout
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _text

__all__: list[str] = []  # helpers of check_dataset, no public names

_SPLIT_CHECKS = ("splits.disjoint", "splits.complete", "splits.consistent")


def _split_files(root: Path) -> dict[str, Path]:
    """The split files a dataset has, by split name."""
    files = {n: root / layout.split_table(n) for n in layout.SPLITS}
    return {n: path for n, path in files.items() if path.is_file()}


def _split_ids(col: _Collector, rel: str, path: Path) -> list[str] | None:
    """The sample ids of one split file (``ids.unique`` for repeats), or None without any."""
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    if "sample_id" not in df.columns:
        col.add("columns", rel, f"columns {', '.join(map(str, df.columns))}", "a sample_id column")
        return None
    sids: list[str] = df["sample_id"].tolist()
    dup = np.flatnonzero(df["sample_id"].duplicated().to_numpy())
    col.add_rows(
        "ids.unique",
        dup,
        lambda i: f"{rel} row {i}",
        lambda i: f"sample_id = {sids[i]!r} again",
        lambda _i: "each id once",
    )
    return sids


def _check_splits(col: _Collector, files: Mapping[str, Path], meta: pd.DataFrame | None) -> None:
    """splits/{train,val,test}.csv: disjoint, all non-excluded samples, as the split column says."""
    ids = _text(meta, "sample_id") if meta is not None else np.array([], dtype=object)
    known = set(ids.tolist())
    split = (
        _text(meta, layout.SPLIT_COLUMN)
        if meta is not None and layout.SPLIT_COLUMN in meta.columns
        else None
    )
    column = dict(zip(ids, split, strict=True)) if split is not None else {}
    member: dict[str, list[str]] = {}
    for name, path in files.items():
        rel = layout.split_table(name)
        for i, sid in enumerate(_split_ids(col, rel, path) or []):
            if sid not in known:
                col.add("splits.complete", f"{rel} row {i}", repr(sid), "a metadata.csv sample")
            elif split is not None and column[sid] != name:
                col.add(
                    "splits.consistent",
                    f"{rel} row {i}",
                    f"{sid} in {name}",
                    f"split column: {column[sid]}",
                )
            names = member.setdefault(sid, [])
            if name not in names:
                names.append(name)
    for sid, names in member.items():
        if len(names) > 1:
            where = ", ".join(layout.split_table(n) for n in names)
            col.add("splits.disjoint", where, f"{sid} in {' and '.join(names)}", "one split")
    for i, sid in enumerate(ids):
        want = column.get(sid)
        if sid not in member and want != layout.EXCLUDED:
            expected = f"in {layout.split_table(want)}" if want else "in train, val or test"
            col.add("splits.complete", f"metadata.csv row {i} ({sid})", "in no split", expected)
