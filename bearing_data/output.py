"""Safe output: checked roots, staged writes that land all at once, and file hashes.

Every command writes into a staging folder inside the dataset root and moves the result into
place only when the whole step succeeded, so a failed or interrupted command leaves the
dataset as it was. Writers return :class:`FileRecord` (path, size, sha256) for the manifest.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import OutputPathError, ParameterError

__all__ = [
    "FileRecord",
    "Stage",
    "check_output_root",
    "encode_image",
    "hash_file",
    "safe_relpath",
    "staged",
]

STAGING_PREFIX = ".bearing-staging-"


@dataclass(frozen=True)
class FileRecord:
    """A file written under the dataset root: POSIX relative path, size in bytes, sha256."""

    path: str
    size: int
    sha256: str


def hash_file(path: Path) -> str:
    """sha256 hex digest of a file, read in chunks."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def safe_relpath(rel: str | PurePosixPath) -> PurePosixPath:
    """A relative POSIX path that cannot escape the root it is joined to."""
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts or not p.parts:
        raise OutputPathError(
            f"path '{rel}' escapes the output folder",
            "use a path relative to the dataset root without '..'",
        )
    return p


def encode_image(
    image: NDArray[np.uint8], fmt: str, jpeg_quality: int = 95, *, bgr: bool = False
) -> bytes:
    """Encode an RGB (or, with ``bgr=True``, BGR) array as JPEG or PNG bytes (deterministic)."""
    if not bgr:
        image = np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2BGR), dtype=np.uint8)
    if fmt == "jpg":
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    elif fmt == "png":
        ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    else:
        raise ParameterError(f"unknown image format '{fmt}'", "use jpg or png")
    if not ok:
        raise OutputPathError(f"OpenCV could not encode a {fmt} image")
    return bytes(buf.tobytes())


def check_output_root(root: Path) -> None:
    """Refuse an output root that is a file or that cannot be created or written."""
    if root.exists() and not root.is_dir():
        raise OutputPathError(
            f"output path '{root}' is a file, not a folder", "choose a folder path for --out"
        )
    probe = root / f"{STAGING_PREFIX}probe-{uuid.uuid4().hex}"
    created = _first_missing(root)
    try:
        root.mkdir(parents=True, exist_ok=True)
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        if created is not None and created.exists():
            shutil.rmtree(created, ignore_errors=True)
        raise OutputPathError(
            f"cannot write to output folder '{root}' ({exc.strerror or exc})",
            "choose a folder you can write to",
        ) from exc
    if created is not None:
        for p in (root, *root.parents):
            p.rmdir()  # only the folders made above, which the probe left empty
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


@dataclass
class Stage:
    """A staging folder whose contents replace their counterparts under ``root`` on commit."""

    root: Path
    path: Path
    records: dict[str, FileRecord] = field(default_factory=dict)
    replace_dirs: set[str] = field(default_factory=set)
    _made: set[str] = field(default_factory=set, repr=False)
    _writer: ThreadPoolExecutor | None = field(default=None, repr=False)
    _pending: deque[Future[None]] = field(default_factory=deque, repr=False)

    #: Batches that may wait for the writer thread before ``write_many`` blocks (bounds memory).
    MAX_PENDING = 4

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
        """Stage a file and remember its size and hash."""
        key = str(safe_relpath(rel))
        folder = key.rpartition("/")[0]
        if folder not in self._made:
            (self.path / folder).mkdir(parents=True, exist_ok=True)
            self._made.add(folder)
        with open(self.path / key, "wb") as fh:
            fh.write(data)
        rec = FileRecord(key, len(data), hashlib.sha256(data).hexdigest())
        self.records[key] = rec
        return rec

    def write_text(self, rel: str, text: str) -> FileRecord:
        return self.write_bytes(rel, text.encode("utf-8"))

    def write_json(self, rel: str, obj: Any) -> FileRecord:
        """Stage a JSON file (2-space indent, keys in insertion order, UTF-8, trailing newline)."""
        return self.write_json_text(rel, json.dumps(obj, indent=2, ensure_ascii=False) + "\n")

    def write_json_text(self, rel: str, text: str) -> FileRecord:
        return self.write_text(rel, text)

    def add_existing(self, rel: str) -> FileRecord:
        """Record a file that was written into the stage by another library (e.g. rasterio)."""
        p = self.path / safe_relpath(rel)
        rec = FileRecord(str(safe_relpath(rel)), p.stat().st_size, hash_file(p))
        self.records[rec.path] = rec
        return rec

    def replace_dir(self, rel: str) -> None:
        """On commit, remove ``root/rel`` before moving the staged folder in (no stale files)."""
        self.replace_dirs.add(str(safe_relpath(rel)))

    def commit(self) -> None:
        """Move every staged file into place; replaced folders are swapped whole."""
        self.flush()
        for rel in sorted(self.replace_dirs):
            target = self.root / rel
            if target.exists():
                shutil.rmtree(target)
            staged_dir = self.path / rel
            if staged_dir.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(staged_dir, target)
        for dirpath, _, filenames in os.walk(self.path):
            for name in filenames:
                src = Path(dirpath) / name
                dest = self.root / src.relative_to(self.path)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dest)
        shutil.rmtree(self.path, ignore_errors=True)


@contextmanager
def staged(root: Path) -> Iterator[Stage]:
    """Stage writes under ``root``; commit on success, remove everything new on failure."""
    check_output_root(root)
    created = _first_missing(root)
    root.mkdir(parents=True, exist_ok=True)
    stage = Stage(root=root, path=root / f"{STAGING_PREFIX}{uuid.uuid4().hex}")
    stage.path.mkdir()
    try:
        yield stage
        stage.commit()
    except BaseException:
        with suppress(BaseException):
            stage.flush()
        shutil.rmtree(stage.path, ignore_errors=True)
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        raise
