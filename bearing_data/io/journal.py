"""The resume journal of a staged command: which work units are complete, with their files.

A unit writes its files, and once all of them are in place records itself: one JSON file per
unit under the stage's journal folder, written to a temporary name and renamed (the record is
what makes the unit count, so the files themselves need no such care). A unit is done when
its record exists and every file it lists is on disk with the recorded size and sha256;
anything else in the stage is an orphan of an interrupted unit and is removed before the
command resumes.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson

from bearing_data.io.codecs import FileRecord, hash_file, json_bytes, write_atomic
from bearing_data.io.staging import JOURNAL_DIR, LOCK_FILE, stage_files

__all__ = ["Journal", "UnitRecord", "write_unit_files"]


@dataclass(frozen=True)
class UnitRecord:
    """A completed unit: its key, the files it wrote and what it returns to the command."""

    key: str
    files: tuple[FileRecord, ...]
    payload: dict[str, Any] = field(default_factory=dict)


def write_unit_files(stage_path: Path, files: Iterable[tuple[str, bytes]]) -> list[FileRecord]:
    """Write a unit's files into the stage under their own names. No temporary name and
    rename per file: until the unit's record exists, a resumed run treats every one of them
    as an orphan (:meth:`Journal.prune`), half-written or not, and a rename per file would
    double the file-system operations of a build (costly on shared cluster storage)."""
    return stage_files(stage_path, files)


def _file_name(key: str) -> str:
    return key.replace("/", "__") + ".json"


class Journal:
    """The unit records of one stage folder."""

    def __init__(self, stage_path: Path) -> None:
        self.stage_path = stage_path
        self.dir = stage_path / JOURNAL_DIR
        self.dir.mkdir(parents=True, exist_ok=True)

    def record(
        self, key: str, files: Iterable[FileRecord], payload: dict[str, Any]
    ) -> dict[str, Any]:
        """Mark a unit complete (call after its files are in place). Returns the payload as
        the journal stores it (plain JSON types, numpy scalars unwrapped), so a fresh unit and
        a resumed one feed exactly the same values to the command."""
        obj = {"key": key, "files": [[f.path, f.size, f.sha256] for f in files], "payload": payload}
        data = json_bytes(obj)
        write_atomic(self.dir / _file_name(key), data)
        stored: dict[str, Any] = orjson.loads(data)["payload"]
        return stored

    def load(self, key: str) -> UnitRecord | None:
        """The unit's record if the unit is complete and its files are intact, else None."""
        path = self.dir / _file_name(key)
        try:
            obj = orjson.loads(path.read_bytes())
            files = tuple(FileRecord(str(p), int(s), str(h)) for p, s, h in obj["files"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
        for f in files:
            p = self.stage_path / f.path
            try:
                if p.stat().st_size != f.size or hash_file(p) != f.sha256:
                    return None
            except OSError:
                return None
        return UnitRecord(key, files, dict(obj.get("payload", {})))

    def completed(self) -> dict[str, UnitRecord]:
        """Every intact unit record (a damaged or incomplete unit is left out)."""
        out: dict[str, UnitRecord] = {}
        for path in sorted(self.dir.glob("*.json")):
            try:
                key = str(orjson.loads(path.read_bytes())["key"])
            except (OSError, ValueError, KeyError, TypeError):
                path.unlink(missing_ok=True)
                continue
            rec = self.load(key)
            if rec is None:
                path.unlink(missing_ok=True)
            else:
                out[key] = rec
        return out

    def prune(self, keep: Iterable[UnitRecord]) -> int:
        """Delete every staged file that no complete unit lists (orphans, tables, temporary
        files of an interrupted run); return how many were removed."""
        listed = {f.path for rec in keep for f in rec.files}
        removed = 0
        for dirpath, _, filenames in os.walk(self.stage_path, topdown=False):
            here = Path(dirpath)
            rel_dir = here.relative_to(self.stage_path)
            if rel_dir.parts and rel_dir.parts[0] == JOURNAL_DIR:
                continue
            for name in filenames:
                rel = (rel_dir / name).as_posix()
                if rel in (LOCK_FILE,) or rel in listed:
                    continue
                (here / name).unlink()
                removed += 1
            if rel_dir.parts and not any(here.iterdir()):
                here.rmdir()
        return removed
