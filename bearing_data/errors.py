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
