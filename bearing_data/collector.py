"""CPython's cycle collector, tuned for a run of work units (see :mod:`bearing_data.parallel`).

A unit's rows and records hold no reference cycles, so collections during a run are pure cost.
"""

from __future__ import annotations

import gc

__all__ = ["GC_GEN0_THRESHOLD", "relax_gc", "restore_gc"]

#: Container allocations between young-generation collections while units run (CPython's
#: default is 700).
GC_GEN0_THRESHOLD = 50_000


def relax_gc() -> tuple[tuple[int, int, int], bool]:
    """Tune CPython's cycle collector for a run of units; returns what :func:`restore_gc` needs.

    What exists now (modules, the city's context) is long-lived, so it is frozen out of the
    collector's sight (unless something froze objects already), and the young generation is
    collected far less often: a unit's rows and records hold no reference cycles, yet every
    collection holds the GIL, and the full ones walked the whole heap. Measured on a lanes run
    of the sample step: 417 collections took 0.2-0.3 s and the run was 3-8 % slower.
    """
    thresholds = gc.get_threshold()
    froze = gc.get_freeze_count() == 0
    if froze:
        gc.freeze()
    gc.set_threshold(max(thresholds[0], GC_GEN0_THRESHOLD), *thresholds[1:])
    return thresholds, froze


def restore_gc(state: tuple[tuple[int, int, int], bool]) -> None:
    """Undo :func:`relax_gc`."""
    thresholds, froze = state
    gc.set_threshold(*thresholds)
    if froze:
        gc.unfreeze()
