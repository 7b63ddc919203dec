"""augment: bad input (one error line, nothing written)."""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    ESCAPES,
    NOT_DATASET,
    TOO_LARGE,
    Case,
    Ctx,
    argv,
    case_id,
    ds,
    ds_dotdot,
    ds_link_out,
    ds_low_memory,
    plain_folder,
    run_case,
)

COMMANDS = ("augment",)


CASES = [
    Case(
        "augment-too-large",
        argv("augment", ds_low_memory, "--split", "all"),
        BAD_DATA,
        (*TOO_LARGE, "augmented images"),
        ("albumentations",),
    ),
    *(
        Case(
            f"augment-escape-{kind}",
            argv("augment", make, "--condition", "fog", "--split", "all"),
            BAD_DATA,
            ESCAPES,
        )
        for kind, make in (("link", ds_link_out), ("dotdot", ds_dotdot))
    ),
    Case(
        "augment-fraction-2",
        argv("augment", ds, "--fraction", 2),
        BAD_USAGE,
        ("--fraction 2.0 must be in (0, 0.25]",),
    ),
    Case(
        "augment-fraction-negative",
        argv("augment", ds, "--fraction", -0.1),
        BAD_USAGE,
        ("--fraction -0.1 must be in (0, 0.25]",),
    ),
    Case(
        "augment-bad-condition",
        argv("augment", ds, "--condition", "lava"),
        BAD_USAGE,
        ("--condition 'lava' is not a weather condition",),
    ),
    Case(
        "augment-bad-protocol",
        argv("augment", ds, "--protocol", "bogus"),
        BAD_USAGE,
        ("unknown protocol 'bogus'",),
    ),
    Case(
        "augment-bad-view",
        argv("augment", ds, "--view", "thermal"),
        BAD_USAGE,
        ("unknown view 'thermal'",),
    ),
    Case(
        "augment-workers-negative",
        argv("augment", ds, "--workers", -1),
        BAD_USAGE,
        ("--workers is -1",),
    ),
    Case(
        "augment-unknown-split",
        argv("augment", ds, "--split", "bogus"),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "augment-empty-split",
        argv("augment", ds, "--split", "excluded"),
        BAD_DATA,
        ("no samples in split 'excluded'",),
    ),
    Case("augment-not-dataset", argv("augment", plain_folder), BAD_DATA, NOT_DATASET),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
