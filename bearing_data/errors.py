"""One place for every error a user can cause, each with the problem and the fix.

Library code raises these; the CLI prints ``str(error)`` as a single line and exits with
``error.exit_code`` (1 for bad data or environment, 2 for bad usage), never with a traceback.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

__all__ = [
    "BearingDataError",
    "DatasetError",
    "DiskFullError",
    "GeoreferenceError",
    "ImageReadError",
    "MissingDependencyError",
    "OutputPathError",
    "ParameterError",
    "RecipeError",
    "StorageError",
    "TooLargeError",
    "WorkerError",
    "environment_error",
    "format_bytes",
    "free_bytes",
]


class BearingDataError(Exception):
    """Base class of user-facing errors: a problem the user can fix, stated with its fix."""

    exit_code = 1

    def __init__(self, problem: str, fix: str | None = None) -> None:
        self.problem = problem.rstrip(".")
        self.fix = (fix[:1].upper() + fix[1:]).rstrip(".") if fix else None
        super().__init__(self.problem if not self.fix else f"{self.problem}. {self.fix}.")

    def __str__(self) -> str:
        text = super().__str__()
        return " ".join(text.split())

    def __reduce__(self) -> tuple[object, ...]:
        # Subclasses take other constructor arguments; rebuild from the final text instead, so
        # an error raised in a worker process (local pool or Dask) reaches the parent intact.
        return (_restore, (type(self), self.problem, self.fix, Exception.__str__(self)))


def _restore(
    cls: type[BearingDataError], problem: str, fix: str | None, text: str
) -> BearingDataError:
    """Unpickle a :class:`BearingDataError` without calling its constructor."""
    err = cls.__new__(cls)
    Exception.__init__(err, text)
    err.problem, err.fix = problem, fix
    return err


class ParameterError(BearingDataError):
    """An impossible or malformed parameter (usage error, exit code 2)."""

    exit_code = 2


class RecipeError(ParameterError):
    """A recipe file that does not validate: names the key and what is allowed."""


class ImageReadError(BearingDataError):
    """An image that is missing, corrupt, truncated or of an unsupported kind."""

    def __init__(self, path: Path | str, reason: str, fix: str | None = None) -> None:
        super().__init__(
            f"cannot read image '{path}': {reason}",
            fix
            or "check that the file is a complete GeoTIFF/JPEG/PNG and re-download or re-export it",
        )


class GeoreferenceError(BearingDataError):
    """An image whose georeference is missing or invalid."""


class DatasetError(BearingDataError):
    """A dataset folder that is missing parts a command needs."""


class OutputPathError(BearingDataError):
    """An output path that cannot be used (a file, not writable, escaping the dataset root)."""


class MissingDependencyError(BearingDataError):
    """An optional dependency that is not installed; names the extra that provides it."""

    def __init__(self, module: str, extra: str) -> None:
        super().__init__(
            f"this feature needs the optional package '{module}'",
            f"install it with: pip install 'bearing-data[{extra}]'",
        )


class WorkerError(BearingDataError):
    """A worker process died (killed, out of memory) or a Dask worker was lost. The finished
    work units are kept, so running the same command again resumes."""

    keeps_progress = True


class SoftwareMismatchError(BearingDataError):
    """Dask workers that run other versions of the software that makes the bytes than the
    process that submits to them (:mod:`bearing_data.provenance`): their units would write
    other bytes. Raised before any unit runs; a resumable command's stage is kept, so the
    same command resumes once the versions match."""

    keeps_progress = True


class StorageError(BearingDataError):
    """The machine, not the input: a permission or a read-only file system stopped a write.
    A resumable command keeps its finished work units, so the same command resumes."""

    keeps_progress = True


class DiskFullError(StorageError):
    """The disk filled up while a command wrote its output."""


class TooLargeError(BearingDataError):
    """A step whose pre-flight estimate (files, bytes, peak memory) exceeds the free disk, the
    available memory or the file limit, refused before it writes anything."""


#: Errnos :func:`environment_error` names: the disk is full, or writing is not allowed.
_NO_SPACE = frozenset({errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)})
_NOT_ALLOWED = frozenset({errno.EACCES, errno.EPERM, errno.EROFS})


def format_bytes(n: int) -> str:
    """A byte count for people: ``1.4 GB``, ``512 kB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


def free_bytes(path: Path) -> int | None:
    """Free bytes on the file system of ``path`` (or of its nearest existing parent); None
    when none can be asked."""
    for p in (path, *path.parents):
        try:
            return shutil.disk_usage(p).free
        except OSError:
            continue
    return None


def _free(path: Path) -> str:
    """Free space on the file system of ``path``, for people."""
    free = free_bytes(path)
    return "free space unknown" if free is None else f"{format_bytes(free)} free there"


def environment_error(
    exc: OSError, where: Path | None = None, *, resumes: bool = False, written: int | None = None
) -> StorageError | None:
    """The one-line error for an ``OSError`` the environment caused while a command wrote
    ``where`` (a full disk, a permission, a read-only file system), or None for any other.

    The one translation of these errnos: the staging writer calls it with what it knows (the
    output root, whether the command resumes, how much it had written), the CLI for the rest.
    """
    named = Path(os.fsdecode(exc.filename)) if exc.filename is not None else None
    path = where or named
    again = "run the same command again" + (": it resumes" if resumes else "")
    if exc.errno in _NO_SPACE:
        place = f" of '{path}'" if path is not None else ""
        done = f"{format_bytes(written)} written by this step so far" if written else ""
        known = ", ".join(filter(None, (_free(path) if path is not None else "", done)))
        return DiskFullError(
            f"the disk is full: no space left on the device{place}" + (f" ({known})" * bool(known)),
            f"free space and {again}",
        )
    if exc.errno in _NOT_ALLOWED:
        target = named or path
        what = "is on a read-only file system" if exc.errno == errno.EROFS else "is not writable"
        return StorageError(
            f"cannot write '{target}': it {what} ({exc.strerror or exc})",
            "make it writable (chmod u+w, or a writable mount) or choose another output "
            f"folder, then {again}",
        )
    return None
