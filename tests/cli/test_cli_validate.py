"""validate: bad input (one error line, nothing written)."""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    PROC_OUT,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    in_ds,
    run_case,
)

COMMANDS = ("validate",)


CASES = [
    # ---- validate (a folder that is not a dataset gets a findings report, by design)
    Case(
        "validate-missing-folder",
        argv("validate", at("nothing-here")),
        BAD_DATA,
        ("nothing-here' does not exist",),
    ),
    Case(
        "validate-max-errors-negative",
        argv("validate", ds, "--max-errors", -1),
        BAD_USAGE,
        ("--max-errors is -1",),
    ),
    Case(
        "validate-json-under-proc",
        argv("validate", ds, "--json", PROC_OUT / "report.json"),
        BAD_DATA,
        ("cannot write --json", str(PROC_OUT)),
    ),
    Case(
        "validate-workers-negative",
        argv("validate", ds, "--deep", "--workers", -2),
        BAD_USAGE,
        ("--workers is -2",),
    ),
    Case(
        "validate-scheduler-unknown",
        argv("validate", ds, "--scheduler", "slurm"),
        BAD_USAGE,
        ("--scheduler is 'slurm'",),
    ),
    Case(
        "validate-json-is-folder",
        argv("validate", ds, "--json", in_ds("sat")),
        BAD_DATA,
        ("--json", "is a folder"),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
