"""The one progress protocol of the library: long steps report to a :class:`Progress` sink.

The CLI passes a sink drawn as a rich progress bar (``cli/_common.progress_bar``); Python
callers pass their own or nothing (:data:`NULL_PROGRESS`).
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["NULL_PROGRESS", "NullProgress", "Progress"]


class Progress(Protocol):
    """Where a long step reports: ``start`` once per task, ``advance`` as units finish."""

    def start(self, description: str, total: int) -> None:
        """A new task of ``total`` units begins."""

    def advance(self, n: int = 1) -> None:
        """``n`` more units are done."""


class NullProgress:
    """A sink that draws nothing (the default of every library function)."""

    def start(self, description: str, total: int) -> None:
        """Nothing to draw."""

    def advance(self, n: int = 1) -> None:
        """Nothing to draw."""


NULL_PROGRESS: Progress = NullProgress()
