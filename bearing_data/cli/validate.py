"""``validate``: every integrity check of a dataset, as a table, and as JSON for machines."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table

from bearing_data.cli._common import DatasetArg, progress_bar
from bearing_data.cli._parallel import AddressOption, SchedulerOption, scheduler_from
from bearing_data.parallel import early_start

if TYPE_CHECKING:
    from bearing_data.validation import ValidationReport

__all__ = ["print_report", "validate_cmd"]

#: What the workers of ``validate --deep`` run (they import it while this process imports it).
INSPECTION = "bearing_data.validation.inspection"

_STYLE = {"pass": "green", "fail": "bold red", "skip": "dim"}


def print_report(out: Console, report: ValidationReport) -> None:
    """The summary table (check, status, count), the listed findings, and one closing line."""
    table = Table(title=f"bearing-data validate {report.root}", title_justify="left")
    table.add_column("check")
    table.add_column("status")
    table.add_column("count", justify="right")
    for row in report.to_dict()["checks"]:
        status = row["status"]
        table.add_row(row["check"], f"[{_STYLE[status]}]{status}[/]", str(row["count"]))
    out.print(table)
    if report.findings:
        found = Table(title="findings", title_justify="left", show_lines=False)
        for name in ("location", "check", "found", "expected"):
            found.add_column(name, overflow="fold")
        for f in report.findings:
            found.add_row(f.location, f.check, f.found, f.expected)
        out.print(found)
    rate = f"{report.stats.get('files', 0)} files, {report.stats.get('samples', 0)} samples"
    if report.ok:
        out.print(f"[green]OK[/]: every check passed ({rate}) in {report.seconds:.1f} s")
        return
    failed = sum(1 for c in report.checks if report.counts.get(c)) + ("internal" in report.counts)
    shown = f"; {len(report.findings)} listed (--max-errors {report.max_errors})"
    out.print(
        f"[bold red]FAILED[/]: {report.total} findings in {failed} checks{shown} "
        f"({rate}) in {report.seconds:.1f} s"
    )


def validate_cmd(
    dataset: DatasetArg,
    deep: Annotated[
        bool, typer.Option("--deep", help="Also decode every image (slower; catches bad bodies).")
    ] = False,
    json_out: Annotated[
        str | None,
        typer.Option("--json", metavar="PATH|-", help="Write the report as JSON ('-': stdout)."),
    ] = None,
    max_errors: Annotated[
        int, typer.Option(help="List at most this many findings (all are counted).")
    ] = 20,
    workers: Annotated[
        int,
        typer.Option(
            help="Worker processes that read, hash and decode the files with --deep, one "
            "block folder per work unit; 0 = all cores (or $BEARING_DATA_WORKERS); 1: threads "
            "in this process, as without --deep. The report is the same for any value."
        ),
    ] = 0,
    scheduler: SchedulerOption = "local",
    scheduler_address: AddressOption = None,
) -> None:
    """Check a dataset: schemas, labels, tiles, files, checksums, ids, splits, paths.

    Prints a table of every check (pass / fail / skip and how many findings) and the first
    findings, each naming the file or row, the check, and the found and expected values.
    Exits 0 only when every check passes, 1 otherwise.
    """
    json_path = None if json_out in (None, "-") else Path(str(json_out))
    sched = scheduler_from(workers, scheduler, scheduler_address)
    with early_start(sched, INSPECTION) if deep else nullcontext():
        from bearing_data.validation import check_dataset

        with progress_bar() as progress:
            report = check_dataset(
                dataset,
                deep=deep,
                max_errors=max_errors,
                progress=progress,
                scheduler=sched if deep else None,
                json_out=json_path,
            )
    # The table goes to stdout, unless the JSON report does.
    print_report(Console(stderr=json_out == "-"), report)
    if json_out == "-":
        typer.echo(report.to_json().decode("utf-8"), nl=False)
    if not report.ok:
        raise typer.Exit(1)
