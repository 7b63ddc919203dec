"""Resume keys: the name of a command's resumable stage, and what an interrupted run left.

The same command on the same inputs (recipe, input files' size and time, the versions of
bearing-data and of the libraries that make the bytes: ``provenance.software_versions``) finds
the stage its interrupted run left and reuses the work units journaled there.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from bearing_data import provenance
from bearing_data.io.journal import Journal, UnitRecord
from bearing_data.io.staging import Stage

__all__ = ["file_state", "job_key", "resume"]


def job_key(command: str, **inputs: Any) -> str:
    """Name of a command's resumable stage: the same command on the same inputs, under the
    same software, finds it."""
    software = provenance.software_versions()
    text = json.dumps({"command": command, "software": software, **inputs}, sort_keys=True,
                      default=str)  # fmt: skip
    return f"{command}-{hashlib.sha256(text.encode()).hexdigest()[:20]}"


def file_state(path: Path | None) -> list[int] | None:
    """Size and modification time of an input file (a changed input is a different job)."""
    if path is None or not path.is_file():
        return None
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def resume(stage: Stage) -> tuple[Journal, dict[str, UnitRecord]]:
    """The stage's journal and its complete units; on a resumed stage, everything else that
    an interrupted run left (orphans, half-written files, tables) is removed first."""
    journal = Journal(stage.path)
    if not stage.resumed:
        return journal, {}
    done = journal.completed()
    journal.prune(done.values())
    return journal, done
