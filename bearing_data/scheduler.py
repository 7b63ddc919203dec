"""Where work units run, as a value the command line parses: :class:`Scheduler` (how many
workers, local or Dask), and the core and worker counts it falls back to (the environment's
``$BEARING_DATA_WORKERS`` and ``$BEARING_DATA_THREADS``, else the cores this process may
use). :mod:`bearing_data.parallel` runs the units on it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

from bearing_data.errors import ParameterError

__all__ = [
    "MAX_LANES",
    "SCHEDULERS",
    "THREADS_ENV",
    "WORKERS_ENV",
    "Scheduler",
    "available_cores",
    "default_threads",
    "default_workers",
]

SCHEDULERS = ("local", "dask")
WORKERS_ENV = "BEARING_DATA_WORKERS"
THREADS_ENV = "BEARING_DATA_THREADS"
#: Most thread-safe units one worker runs at once: past this, the units' own Python (which
#: holds the GIL) is the bottleneck and more threads only add switching.
MAX_LANES = 4


def available_cores() -> int:
    """The cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _env_count(name: str) -> int:
    """A positive whole number from the environment variable ``name``; 0 when unset."""
    env = os.environ.get(name, "").strip()
    if not env:
        return 0
    try:
        n = int(env)
    except ValueError:
        raise ParameterError(
            f"${name} is '{env}'", "set it to a whole number of at least 1"
        ) from None
    return max(n, 0)


def default_workers() -> int:
    """``$BEARING_DATA_WORKERS`` when set, else every core this process may use."""
    return _env_count(WORKERS_ENV) or available_cores()


def default_threads() -> int:
    """``$BEARING_DATA_THREADS`` when set, else one per core (at most :data:`MAX_LANES`)."""
    return _env_count(THREADS_ENV) or min(MAX_LANES, available_cores())


@dataclass(frozen=True)
class Scheduler:
    """Where work units run: ``workers`` processes (0: :func:`default_workers`), on this
    machine (``local``) or on Dask (a ``LocalCluster``, or the cluster at ``address``).
    ``threads`` sets the :attr:`lanes` of a single local worker (0: :func:`default_threads`).
    """

    workers: int = 0
    kind: Literal["local", "dask"] = "local"
    address: str | None = None
    threads: int = 0

    def __post_init__(self) -> None:
        if self.workers < 0:
            raise ParameterError(f"--workers is {self.workers}", "give 1 or more (0: all cores)")
        if self.kind not in SCHEDULERS:
            raise ParameterError(
                f"--scheduler is '{self.kind}'", f"choose one of {', '.join(SCHEDULERS)}"
            )
        if self.threads < 0:
            raise ParameterError(f"threads is {self.threads}", "give 1 or more (0: all cores)")
        _env_count(THREADS_ENV)  # a malformed $BEARING_DATA_THREADS fails before any work
        if self.address is not None and self.kind != "dask":
            raise ParameterError(
                "--scheduler-address needs --scheduler dask", "add --scheduler dask"
            )

    @property
    def n_workers(self) -> int:
        return self.workers or default_workers()

    @property
    def lanes(self) -> int:
        """Units that run at once in this process, on threads, when there is one local
        worker and the unit is :func:`thread_safe`: ``threads``, else :func:`default_threads`.
        A unit whose heavy work releases the GIL (OpenCV warps and encodes, hashing, file
        writes) then uses the cores one worker would leave idle."""
        if self.kind != "local" or self.n_workers > 1:
            return 1
        return self.threads or default_threads()

    @property
    def one_thread(self) -> bool:
        """One local worker on one lane on a machine with more cores: the caller asked for
        one thread (``threads=1``, ``$BEARING_DATA_THREADS=1``), so the libraries' own
        threads (OpenCV's, GDAL's) are held to one as well."""
        local_one = self.kind == "local" and self.n_workers == 1
        return local_one and self.lanes == 1 and available_cores() > 1

    def describe(self) -> str:
        where = self.address or ("a local Dask cluster" if self.kind == "dask" else "local")
        return f"{self.n_workers} worker{'s' * (self.n_workers != 1)} ({where})"
