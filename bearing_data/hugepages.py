"""numpy's transparent huge pages, turned off while work units run (see :mod:`.parallel`).

numpy advises the kernel to back every array of 4 MiB or more with 2 MiB pages. A build's
arrays of that size are a city's pixels and DSM, each written once and read in order, so
huge pages save it little, while the first touch of each such array makes the kernel find
(compact) and zero whole 2 MiB pages. On the 2-core test machine a fresh copy of a 48 MiB
city took 70-640 ms with the advice and 80-110 ms without; the 90k build spent about 3 s of
kernel time on it (``benchmarks/README.md``). A user's own ``NUMPY_MADVISE_HUGEPAGE`` is
left to decide. The local pool's workers and the process that runs an executor are held;
a Dask cluster's workers keep numpy's default (set the variable where they start).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["HUGEPAGE_ENV", "hold_small_pages", "restore_pages"]

#: numpy's own switch, read when numpy is imported; when set, the toolkit leaves it alone.
HUGEPAGE_ENV = "NUMPY_MADVISE_HUGEPAGE"


def _switch() -> Callable[[bool], Any] | None:
    """numpy's runtime switch (it returns the previous setting), or None if it has none."""
    try:
        from numpy._core.multiarray import (  # type: ignore[attr-defined]  # numpy >= 2
            _set_madvise_hugepage,
        )
    except ImportError:
        try:
            from numpy.core.multiarray import _set_madvise_hugepage  # type: ignore[no-redef]
        except ImportError:
            return None
    return _set_madvise_hugepage  # type: ignore[no-any-return]


def hold_small_pages() -> bool | None:
    """Stop numpy advising huge pages in this process; the previous setting, for
    :func:`restore_pages`, or None when ``$NUMPY_MADVISE_HUGEPAGE`` is set (the user's
    choice) or this numpy has no switch."""
    switch = None if HUGEPAGE_ENV in os.environ else _switch()
    return None if switch is None else bool(switch(False))


def restore_pages(state: bool | None) -> None:
    """Undo :func:`hold_small_pages`."""
    if state is not None and (switch := _switch()) is not None:
        switch(state)
