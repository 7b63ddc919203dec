"""export-reference: bad input (one error line, nothing written)."""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    ESCAPES,
    PROC_OUT,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    ds_dotdot,
    ds_link_out,
    in_ds,
    out_dir,
    run_case,
)

COMMANDS = ("export-reference",)


def _export_not_dataset(ctx: Ctx) -> list[object]:
    folder = ctx.tmp / "plain"
    folder.mkdir()
    return ["export-reference", folder, "--out", out_dir(ctx)]


CASES = [
    Case(
        "export-reference-not-dataset",
        _export_not_dataset,
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case(
        "export-reference-bad-paths",
        argv("export-reference", ds, "--out", at("exp"), "--paths", "weird"),
        BAD_USAGE,
        ("--paths is 'weird'",),
    ),
    Case(
        "export-reference-bad-view",
        argv("export-reference", ds, "--out", at("exp"), "--view", "thermal"),
        BAD_USAGE,
        ("--view is 'thermal'",),
    ),
    Case(
        "export-reference-out-not-empty",
        argv("export-reference", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("exists and is not empty",),
    ),
    *(
        Case(
            f"export-reference-escape-{kind}-{view}",
            argv("export-reference", make, "--out", at("exp"), "--view", view),
            BAD_DATA,
            ESCAPES,
        )
        for kind, make in (("link", ds_link_out), ("dotdot", ds_dotdot))
        for view in ("sat", "uav")
    ),
    Case(
        "export-reference-out-under-proc",
        argv("export-reference", ds, "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
