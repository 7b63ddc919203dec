"""Compiled per-pixel kernels of the UAV renderer: the one ``numba`` decorator they all use.

The ray cast and the colour pass are loops over pixels with early exits (a ray stops at its
first hit), which numpy can only express with whole-array temporaries that cost more than the
arithmetic; ``numba`` compiles them to machine code. Settings: ``cache=True`` (the machine code
is kept on disk, so a fresh process, a spawned worker or a test run loads it in milliseconds
instead of compiling for seconds), ``nogil=True`` (threads may render side by side),
``fastmath=False`` (IEEE arithmetic: the same bytes wherever the code runs),
``error_model="numpy"`` (a division by zero gives inf, as in numpy, instead of a check on
every division), single-threaded
(parallelism comes from worker processes).

Where the package's own ``__pycache__`` folders cannot be written (a read-only site-packages),
numba keeps its cache in the user's cache folder; where neither can be written and
``NUMBA_CACHE_DIR`` is not set, this module points numba at a folder in the system's temporary
directory, so importing never fails for want of a cache location.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba

__all__ = ["inline", "kernel"]

_F = TypeVar("_F", bound=Callable[..., Any])


def _writable(folder: Path) -> bool:
    """Whether files can be created in ``folder`` (created if missing)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _ensure_cache_dir() -> None:
    """Give numba a writable cache folder when neither its in-tree nor its user-wide one is."""
    if os.environ.get("NUMBA_CACHE_DIR") or getattr(numba.config, "CACHE_DIR", ""):
        return
    if _writable(Path(__file__).with_name("__pycache__")):
        return
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    if _writable(user):
        return
    setattr(numba.config, "CACHE_DIR", str(Path(tempfile.gettempdir()) / "bearing-data-numba"))  # noqa: B010


_ensure_cache_dir()


def kernel(fn: _F) -> _F:
    """``numba.njit`` with the renderer's settings (see the module docstring)."""
    return cast(_F, numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")(fn))


def inline(fn: _F) -> _F:
    """A helper of kernels, inlined into them by numba (a call between compiled functions
    would count references to every array argument, atomically: more than the work)."""
    return cast(
        _F, numba.njit(inline="always", nogil=True, fastmath=False, error_model="numpy")(fn)
    )
