"""Safe output: checked roots and staged writes that land all at once.

Every command writes into a staging folder inside the dataset root and moves the result into
place only when the whole step succeeded, so a failed or interrupted command leaves the
dataset as it was. Writers return :class:`~bearing_data.io.codecs.FileRecord` (path, size,
sha256) for the manifest.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import uuid
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager, nullcontext, suppress
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import orjson

from bearing_data.errors import OutputPathError, environment_error
from bearing_data.io.codecs import (
    FileRecord,
    atomic_path,
    hash_file,
    json_bytes,
    sha256_hex,
    write_atomic,
    write_bytes,
    write_parts,
)

__all__ = [
    "Stage",
    "check_output_path",
    "check_output_root",
    "finish_interrupted",
    "probe_writable",
    "relkey",
    "resolves_inside",
    "safe_relpath",
    "stage_file",
    "stage_files",
    "staged",
    "staged_bytes",
]


STAGING_PREFIX = ".bearing-staging-"


#: Inside a stage: the resume journal (and the commit marker), and the lock of its owner.
JOURNAL_DIR = ".bearing-journal"


LOCK_FILE = ".bearing-lock"


COMMIT_MARKER = "commit.json"


_PROBE_PREFIX = ".bearing-probe-"


def relkey(rel: str | PurePosixPath) -> str:
    """The normal form of a dataset-relative POSIX path (``a//./b/`` -> ``a/b``), refusing
    one that could escape the root it is joined to. String operations only: a build checks
    every file it writes."""
    text = str(rel)
    parts = [p for p in text.split("/") if p and p != "."]
    if text.startswith("/") or ".." in parts or not parts:
        raise OutputPathError(
            f"path '{rel}' escapes the output folder",
            "use a path relative to the dataset root without '..'",
        )
    return "/".join(parts)


def safe_relpath(rel: str | PurePosixPath) -> PurePosixPath:
    """A relative POSIX path that cannot escape the root it is joined to (see :func:`relkey`)."""
    return PurePosixPath(relkey(rel))


def resolves_inside(path: str | Path, top: str, folders: dict[str, str] | None = None) -> bool:
    """Whether ``path``, every symbolic link on the way followed, lies in the folder ``top``
    (itself a resolved path): the check that keeps a file outside a dataset from leaving
    through it. ``folders`` caches resolved folders between calls (one ``realpath`` per
    folder, not per file: a file that is not a link resolves to its resolved folder + name)."""
    text = os.fspath(path)
    if folders is None or os.path.islink(text):
        real = os.path.realpath(text)
    else:
        folder, name = os.path.split(text)
        real_folder = folders.get(folder)
        if real_folder is None:
            real_folder = folders[folder] = os.path.realpath(folder)
        real = os.path.join(real_folder, name)
    return real == top or real.startswith(top.rstrip(os.sep) + os.sep)


def _tree_bytes(folder: Path) -> int:
    """Bytes of the files under ``folder`` (what a failed step had written)."""
    total = 0
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            with suppress(OSError):
                total += os.lstat(os.path.join(dirpath, name)).st_size
    return total


def check_output_root(root: Path) -> None:
    """Refuse an output root that is a file or that cannot be created or written."""
    if root.exists() and not root.is_dir():
        raise OutputPathError(
            f"output path '{root}' is a file, not a folder", "choose a folder path for --out"
        )
    try:
        probe_writable(root)
    except OSError as exc:
        raise OutputPathError(
            f"cannot write to output folder '{root}' ({exc.strerror or exc})",
            "choose a folder you can write to",
        ) from exc


def check_output_path(path: Path, option: str, *, folder: bool = False) -> None:
    """Refuse an output path before any work is done: a folder given for a file (or a file for
    a folder), or a place that cannot be created or written to. Leaves nothing behind.
    ``option`` names the path in the message: the command-line option it stands for."""
    if folder and path.exists() and not path.is_dir():
        raise OutputPathError(f"{option} '{path}' is a file", "give a folder path")
    if not folder and path.is_dir():
        raise OutputPathError(f"{option} '{path}' is a folder", "give a file path")
    where = path if folder else path.parent
    existing = next(p for p in (where, *where.parents, Path(".")) if p.exists())
    if not existing.is_dir():
        raise OutputPathError(
            f"cannot write {option} '{path}': '{existing}' is a file",
            "choose a folder you can write to",
        )
    try:
        probe_writable(where)
    except OSError as exc:
        raise OutputPathError(
            f"cannot write {option} '{path}' ({exc.strerror or exc})",
            "choose a folder you can write to",
        ) from exc


def probe_writable(folder: Path) -> None:
    """Create ``folder`` (and missing parents) and a file in it, then remove all of that:
    raises ``OSError`` when it cannot be written, and leaves nothing behind either way."""
    created = _first_missing(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=_PROBE_PREFIX, dir=folder)
        os.close(fd)
        os.unlink(probe)
    finally:
        if created is not None:
            for p in (folder, *folder.parents):
                with suppress(OSError):
                    p.rmdir()  # only the folders made here, which the probe left empty
                if p == created:
                    break


def _first_missing(path: Path) -> Path | None:
    """The outermost folder of ``path`` that does not exist yet (None when ``path`` exists)."""
    missing = None
    for p in (path, *path.parents):
        if p.exists():
            break
        missing = p
    return missing


def stage_file(
    stage_path: Path,
    rel: str,
    data: bytes,
    made: set[str] | None = None,
    *,
    atomic: bool = True,
) -> FileRecord:
    """Write one dataset-relative file into a stage folder (atomically, unless ``atomic`` is
    false: the caller's journal vouches for it instead); its record. ``made`` remembers the
    folders already created (one ``mkdir`` per folder, not per file)."""
    key = relkey(rel)
    folder = key.rpartition("/")[0]
    base = os.fspath(stage_path)
    if made is None or folder not in made:
        os.makedirs(os.path.join(base, folder), exist_ok=True)
        if made is not None:
            made.add(folder)
    target = os.path.join(base, key)
    if atomic:
        write_atomic(target, data)
    else:
        write_bytes(target, data)
    return FileRecord.of(key, data)


#: Whether files can be opened relative to an open folder here (not on Windows).
_DIR_FDS = os.open in os.supports_dir_fd and hasattr(os, "O_DIRECTORY")


def stage_files(stage_path: Path, files: Iterable[tuple[str, bytes]]) -> list[FileRecord]:
    """:func:`stage_file` (not atomic) for many files, most of them in a few folders (a work
    unit's): each folder's path is checked and created once and held open, and each file
    is created by name inside it, so a file costs its open, write, close and hash only."""
    base = os.fspath(stage_path)
    if not _DIR_FDS:  # pragma: no cover - Windows
        made: set[str] = set()
        return [stage_file(stage_path, rel, data, made, atomic=False) for rel, data in files]
    folders: dict[str, tuple[int, str]] = {}  # folder as given -> (open folder, key prefix)
    out: list[FileRecord] = []
    try:
        for rel, data in files:
            folder, _, name = rel.rpartition("/")
            if name in ("", ".", ".."):  # not a file name: the general path says what it is
                out.append(stage_file(stage_path, rel, data, atomic=False))
                continue
            opened = folders.get(folder)
            if opened is None:  # the first file of a folder checks the whole path
                if len(folders) >= _OPEN_FOLDERS:
                    _close_all(folders)
                key = relkey(rel).rpartition("/")[0]
                os.makedirs(os.path.join(base, key), exist_ok=True)
                fd = os.open(os.path.join(base, key), os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
                opened = folders[folder] = (fd, f"{key}/" if key else "")
            write_bytes(name, data, dir_fd=opened[0])
            out.append(FileRecord(opened[1] + name, len(data), sha256_hex(data)))
    finally:
        _close_all(folders)
    return out


#: Folders :func:`stage_files` holds open at most (a unit writes into one to three).
_OPEN_FOLDERS = 32


def _close_all(folders: dict[str, tuple[int, str]]) -> None:
    for fd, _ in folders.values():
        os.close(fd)
    folders.clear()


@dataclass
class Stage:
    """A staging folder whose contents replace their counterparts under ``root`` on commit.

    A resumable stage (``resumable=True``) has a fixed name derived from the command and its
    inputs; it survives an interruption, and the same command run again finds it
    (``resumed=True``) and its journal (:mod:`bearing_data.io.journal`).
    """

    root: Path
    path: Path
    records: dict[str, FileRecord] = field(default_factory=dict)
    replace_dirs: set[str] = field(default_factory=set)
    resumable: bool = False
    resumed: bool = False
    _made: set[str] = field(default_factory=set, repr=False)
    _writer: ThreadPoolExecutor | None = field(default=None, repr=False)
    _pending: deque[Future[None]] = field(default_factory=deque, repr=False)

    #: Batches that may wait for the writer thread before ``write_many`` blocks (bounds memory).
    MAX_PENDING = 4

    def current(self, name: str) -> Path:
        """Where ``name`` stands now: the staged copy if this step wrote one, else the root's."""
        staged_copy = self.path / name
        return staged_copy if staged_copy.is_file() else self.root / name

    def write_many(self, files: Iterable[tuple[str, bytes]]) -> None:
        """Stage many files on a background thread, so disk writes and hashing overlap the
        caller's work; :meth:`flush` (called by :meth:`commit`) waits for them."""
        if self._writer is None:
            self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stage-writer")
        batch = list(files)
        self._pending.append(self._writer.submit(self._write_batch, batch))
        while len(self._pending) > self.MAX_PENDING:
            self._pending.popleft().result()

    def _write_batch(self, batch: list[tuple[str, bytes]]) -> None:
        for rel, data in batch:
            self.write_bytes(rel, data)

    def flush(self) -> None:
        """Wait for background writes; re-raise the first error one of them hit."""
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            if self._writer is not None and not self._pending:
                self._writer.shutdown(wait=True)
                self._writer = None

    def file(self, rel: str | PurePosixPath) -> Path:
        """Staged location of a dataset-relative path, parent folders created."""
        target = self.path / safe_relpath(rel)
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def write_bytes(self, rel: str, data: bytes) -> FileRecord:
        """Stage a file and remember its size and hash. Atomically in a resumable stage only:
        the files of any other stage are seen by nobody before its commit, and a stage that
        never commits is removed whole."""
        rec = stage_file(self.path, rel, data, self._made, atomic=self.resumable)
        self.records[rec.path] = rec
        return rec

    def write_text(self, rel: str, text: str) -> FileRecord:
        return self.write_bytes(rel, text.encode("utf-8"))

    def write_parts(self, rel: str, parts: Sequence[bytes]) -> FileRecord:
        """:meth:`write_bytes` of the joined ``parts``, written from them
        (:func:`~bearing_data.io.codecs.write_parts`)."""
        target = self.file(key := relkey(rel))
        with atomic_path(target) if self.resumable else nullcontext(target) as part:
            write_parts(part, parts)
        self.records[key] = rec = FileRecord.of_parts(key, parts)
        return rec

    def write_json(self, rel: str, obj: Any) -> FileRecord:
        """Stage a JSON file (2-space indent, keys in insertion order, UTF-8, trailing newline)."""
        return self.write_bytes(rel, json_bytes(obj, indent=True))

    def add_existing(self, rel: str) -> FileRecord:
        """Record a file that was written into the stage by another library (e.g. rasterio)."""
        p = self.path / safe_relpath(rel)
        rec = FileRecord(str(safe_relpath(rel)), p.stat().st_size, hash_file(p))
        self.records[rec.path] = rec
        return rec

    def add_records(self, records: Iterable[FileRecord]) -> None:
        """Record files a work unit wrote into the stage (in a worker process, or earlier)."""
        for rec in records:
            self.records[rec.path] = rec

    def replace_dir(self, rel: str) -> None:
        """On commit, remove ``root/rel`` before moving the staged folder in (no stale files)."""
        self.replace_dirs.add(str(safe_relpath(rel)))

    def commit(self) -> None:
        """Move every staged file into place; replaced folders are swapped whole.

        A marker written first lets an interrupted commit be finished later
        (:func:`finish_interrupted`), so the dataset never stays half old, half new.
        """
        self.flush()
        for rel in self.replace_dirs:
            (self.path / rel).mkdir(parents=True, exist_ok=True)
        marker = self.path / JOURNAL_DIR / COMMIT_MARKER
        marker.parent.mkdir(exist_ok=True)
        write_atomic(marker, json_bytes({"replace_dirs": sorted(self.replace_dirs)}))
        _finish_commit(self.root, self.path, sorted(self.replace_dirs))


def _finish_commit(root: Path, path: Path, replace_dirs: list[str]) -> None:
    """Move a stage's content into ``root``; safe to run again after an interruption."""
    for rel in replace_dirs:
        staged_dir, target = path / rel, root / rel
        if not staged_dir.exists():  # moved by an earlier, interrupted attempt
            continue
        if target.exists():
            shutil.rmtree(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged_dir, target)
        if not any(target.iterdir()):
            target.rmdir()
    base, top = os.fspath(path), os.fspath(root)
    for dirpath, dirnames, filenames in os.walk(base):
        if dirpath == base:
            dirnames[:] = [d for d in dirnames if d != JOURNAL_DIR]
            filenames = [n for n in filenames if n != LOCK_FILE]
        if not filenames:
            continue
        dest = os.path.join(top, os.path.relpath(dirpath, base))
        os.makedirs(dest, exist_ok=True)  # once per folder, not per file
        for name in filenames:
            os.replace(os.path.join(dirpath, name), os.path.join(dest, name))
    shutil.rmtree(path, ignore_errors=True)


def _lock(path: Path) -> int | None:
    """Hold the lock of a stage folder; None when another live process holds it."""
    fd = os.open(path / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    if sys.platform == "win32":  # pragma: no cover - no advisory locks; single user assumed
        return fd
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _recover(root: Path, keep: str | None) -> bool:
    """Deal with stage folders that no live process owns: finish an interrupted commit, keep
    the stage named ``keep`` (the command about to resume), remove the rest. Returns whether
    the ``keep`` stage had a commit to finish (its command is then complete)."""
    finished_keep = False
    for p in sorted(root.glob(f"{STAGING_PREFIX}*")):
        if not p.is_dir():
            continue
        fd = _lock(p)
        if fd is None:  # a live command is using it
            continue
        try:
            marker = p / JOURNAL_DIR / COMMIT_MARKER
            if marker.is_file():
                dirs = list(orjson.loads(marker.read_bytes())["replace_dirs"])
                _finish_commit(root, p, dirs)
                finished_keep = finished_keep or p.name == keep
            elif p.name != keep:
                shutil.rmtree(p, ignore_errors=True)
        finally:
            os.close(fd)
    return finished_keep


def stage_name(resume_key: str) -> str:
    """Folder name of the resumable stage of a command with this key."""
    return f"{STAGING_PREFIX}{resume_key}"


def finish_interrupted(root: Path, resume_key: str) -> bool:
    """Before a resumable command starts: finish its own interrupted commit, if any (then the
    command has nothing left to do and this returns True), and clear stale stages."""
    if not root.is_dir():
        return False
    return _recover(root, stage_name(resume_key))


def staged_bytes(root: Path, resume_key: str) -> int:
    """Bytes an interrupted run of the command with this key left in its stage (0 if none):
    what a resumed run need not find free again."""
    path = root / stage_name(resume_key)
    return _tree_bytes(path) if path.is_dir() else 0


def is_stage(path: Path) -> bool:
    """Whether ``path`` is a staging folder (not part of the dataset)."""
    return path.name.startswith(STAGING_PREFIX)


@contextmanager
def staged(root: Path, *, resume_key: str | None = None) -> Iterator[Stage]:
    """Stage writes under ``root``; commit on success, remove everything new on failure.

    With ``resume_key`` the stage is resumable: an interruption (Ctrl-C, a kill, power loss)
    leaves it for the same command to pick up, once anything was written into it (a lock and
    an empty journal are not kept); any other failure removes it."""
    check_output_root(root)
    created = _first_missing(root)
    root.mkdir(parents=True, exist_ok=True)
    name = stage_name(resume_key) if resume_key else f"{STAGING_PREFIX}{uuid.uuid4().hex}"
    _recover(root, name)
    path = root / name
    resumed = path.is_dir()
    path.mkdir(exist_ok=True)
    fd = _lock(path)
    if fd is None:
        raise OutputPathError(
            f"another bearing-data command is writing the same output in '{root}'",
            "wait for it to finish",
        )
    stage = Stage(root=root, path=path, resumable=resume_key is not None, resumed=resumed)
    try:
        yield stage
        stage.commit()
    except BaseException as exc:
        with suppress(BaseException):
            stage.flush()
        err = None
        if isinstance(exc, OSError) and environment_error(exc) is not None:
            # a full disk or a refused write: say so, with what was written and the fix
            written = _tree_bytes(stage.path)
            err = environment_error(exc, root, resumes=stage.resumable, written=written)
        interrupted = isinstance(exc, KeyboardInterrupt) or getattr(
            err or exc, "keeps_progress", False
        )
        if not (stage.resumable and interrupted and _tree_bytes(stage.path)):  # else: kept
            shutil.rmtree(stage.path, ignore_errors=True)
            if created is not None:
                shutil.rmtree(created, ignore_errors=True)
        if err is not None:
            raise err from exc
        raise
    finally:
        os.close(fd)
