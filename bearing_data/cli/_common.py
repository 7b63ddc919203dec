"""What every command shares: the error-to-one-line policy, progress bars, option aliases."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.progress import Progress as RichProgress
from typer.core import TyperGroup

from bearing_data.errors import BearingDataError, environment_error
from bearing_data.progress import Progress

__all__ = [
    "BearingGroup",
    "DatasetArg",
    "DryRunOption",
    "ForceSizeOption",
    "OutOption",
    "console",
    "progress_bar",
    "step_bar",
]

console = Console(stderr=True)

DatasetArg = Annotated[
    Path, typer.Argument(help="Dataset folder (made by 'bearing-data build' or 'tile').")
]
OutOption = Annotated[Path, typer.Option("--out", "-o", help="Output folder.")]
ForceSizeOption = Annotated[
    bool,
    typer.Option(
        "--force-size",
        help="Go ahead even when the pre-flight estimate exceeds the free disk, the available "
        "memory or 10 million files.",
    ),
]
DryRunOption = Annotated[
    bool,
    typer.Option(
        "--dry-run", help="Print the pre-flight estimate (files, bytes, memory); write nothing."
    ),
]


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class _InterruptedError(Exception):
    """Ctrl-C while a command ran, raised past typer, which makes it a silent exit code 130."""


class BearingGroup(TyperGroup):
    """Root command group: user errors become one line on stderr and an exit code, no traceback.

    Exit codes: 0 success, 1 bad data or environment, 2 bad usage (unknown option, impossible
    parameter), 130 interrupted.
    """

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as exc:
            raise _InterruptedError from exc

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        from typer._click.exceptions import ClickException, NoArgsIsHelpError

        try:
            rv = super().main(
                args=args,
                prog_name=prog_name,
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
        except NoArgsIsHelpError as exc:
            exc.show()
            code = 0
        except ClickException as exc:
            hint = " (see --help)" if exc.exit_code == 2 else ""
            typer.echo(f"Error: {_one_line(exc.format_message())}{hint}", err=True)
            code = exc.exit_code
        except BearingDataError as exc:
            typer.echo(f"Error: {exc}", err=True)
            code = exc.exit_code
        except (typer.Abort, KeyboardInterrupt, _InterruptedError):
            typer.echo(
                "Aborted. build and sample resume where they stopped when the same command "
                "is run again.",
                err=True,
            )
            code = 130
        except OSError as exc:  # a full disk or a permission outside a staged write
            typer.echo(f"Error: {_one_line(str(environment_error(exc) or exc))}", err=True)
            code = 1
        else:
            code = rv if isinstance(rv, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


class RichProgressAdapter(Progress):
    """The library's progress callbacks drawn as one rich bar per step."""

    def __init__(self, bar: RichProgress) -> None:
        self.bar = bar
        self.task: TaskID | None = None

    def start(self, description: str, total: int) -> None:
        if self.task is not None:
            self.bar.update(self.task, completed=self.bar.tasks[-1].total)
        self.task = self.bar.add_task(description, total=total)

    def advance(self, n: int = 1) -> None:
        if self.task is not None:
            self.bar.advance(self.task, n)


def _rich_bar(label: str, *extra: TextColumn) -> RichProgress:
    """A rich bar on stderr (label, bar, count, ``extra``, times), drawn only on a terminal."""
    return RichProgress(
        TextColumn(label),
        BarColumn(),
        MofNCompleteColumn(),
        *extra,
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not console.is_terminal,
    )


@contextmanager
def progress_bar() -> Iterator[Progress]:
    """A progress sink for library calls; drawn only when stderr is a terminal."""
    with _rich_bar("{task.description:<18}") as bar:
        yield RichProgressAdapter(bar)


@contextmanager
def step_bar(label: str) -> Iterator[Callable[[int, int, str], None]]:
    """One bar with a line of text, for loops that report more than a count (training):
    yields ``update(completed, total, info)``."""
    with _rich_bar(label, TextColumn("{task.fields[info]}")) as bar:
        task = bar.add_task(label, total=None, info="")

        def update(completed: int, total: int, info: str) -> None:
            bar.update(task, completed=completed, total=total, info=info)

        yield update
