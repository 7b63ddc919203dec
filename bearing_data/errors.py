"""One place for every error a user can cause, each with the problem and the fix.

Library code raises these; the CLI prints ``str(error)`` as a single line and exits with
``error.exit_code`` (1 for bad data or environment, 2 for bad usage), never with a traceback.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "BearingDataError",
    "DatasetError",
    "GeoreferenceError",
    "ImageReadError",
    "MissingDependencyError",
    "OutputPathError",
    "ParameterError",
    "RecipeError",
    "WorkerError",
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
