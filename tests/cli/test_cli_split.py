"""split: bad input (one error line, nothing written)."""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    NOT_DATASET,
    Case,
    Ctx,
    argv,
    case_id,
    ds,
    plain_folder,
    run_case,
)

COMMANDS = ("split",)


CASES = [
    Case(
        "split-bad-strategy",
        argv("split", ds, "--strategy", "bogus"),
        BAD_USAGE,
        ("--strategy 'bogus' is unknown",),
    ),
    Case(
        "split-ratios-sum",
        argv("split", ds, "--ratios", "0.5,0.5,0.5"),
        BAD_USAGE,
        ("sum to 1.5, not 1",),
    ),
    Case(
        "split-ratios-not-numbers",
        argv("split", ds, "--ratios", "a,b,c"),
        BAD_USAGE,
        ("--ratios 'a,b,c' is not three numbers",),
    ),
    Case(
        "split-city-needs-two-cities",
        argv("split", ds, "--strategy", "city", "--test-city", "zz9"),
        BAD_USAGE,
        ("needs at least two cities",),
    ),
    Case(
        "split-cell-0",
        argv("split", ds, "--strategy", "region", "--cell", 0),
        BAD_USAGE,
        ("--cell is 0",),
    ),
    Case(
        "split-val-test-buffer-not-region",
        argv("split", ds, "--no-val-test-buffer"),
        BAD_USAGE,
        ("--val-test-buffer applies only to --strategy region",),
    ),
    Case("split-not-dataset", argv("split", plain_folder), BAD_DATA, NOT_DATASET),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
