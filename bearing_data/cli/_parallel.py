"""The options every command with work units shares: how many workers, and where they run."""

from __future__ import annotations

from typing import Annotated

import typer

from bearing_data.parallel import Scheduler

__all__ = ["AddressOption", "SchedulerOption", "WorkersOption", "scheduler_from"]

WorkersOption = Annotated[
    int,
    typer.Option(
        "--workers",
        help="Worker processes; 0 = all cores (or $BEARING_DATA_WORKERS). With 1, the blocks "
        "of build and sample still run on one thread per core in that process. The output is "
        "the same bytes for any value.",
    ),
]
SchedulerOption = Annotated[
    str,
    typer.Option(
        "--scheduler",
        help="Where work units run: 'local' (a process pool) or 'dask' (needs the [dask] "
        "extra; a local cluster unless --scheduler-address is given).",
    ),
]
AddressOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler-address",
        help="An existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (inputs and --out must be "
        "on storage every worker can reach).",
    ),
]


def scheduler_from(workers: int, scheduler: str, address: str | None) -> Scheduler:
    """The :class:`Scheduler` the options describe (validated, one-line errors)."""
    kind = scheduler.strip().lower()
    return Scheduler(workers=workers, kind=kind, address=address)  # type: ignore[arg-type]
