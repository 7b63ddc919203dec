"""score and curate: bad input (one error line, nothing written)."""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    NOT_DATASET,
    PROC_OUT,
    Case,
    Ctx,
    argv,
    case_id,
    ds,
    in_ds,
    plain_folder,
    run_case,
)

COMMANDS = ("score", "curate")


CASES = [
    # ---- score
    Case("score-not-dataset", argv("score", plain_folder), BAD_DATA, NOT_DATASET),
    Case(
        "score-dup-distance-negative",
        argv("score", ds, "--dup-distance", -1),
        BAD_USAGE,
        ("near-duplicate distance -1.0 px",),
    ),
    Case(
        "score-dup-heading-negative",
        argv("score", ds, "--dup-heading", -5),
        BAD_USAGE,
        ("heading -5.0 deg",),
    ),
    Case(
        "score-threads-negative",
        argv("score", ds, "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
    ),
    # ---- curate
    Case("curate-no-rule", argv("curate", ds), BAD_USAGE, ("no curation rule given",)),
    Case(
        "curate-max-nodata-above-1",
        argv("curate", ds, "--max-nodata", 1.5),
        BAD_USAGE,
        ("--max-nodata 1.5 is not in [0, 1]",),
    ),
    Case(
        "curate-texture-not-scored",
        argv("curate", ds, "--min-texture", 2),
        BAD_DATA,
        ("no 'texture' column", "bearing-data score"),
    ),
    Case(
        "curate-top-negative",
        argv("curate", ds, "--max-nodata", 0.5, "--top", -1),
        BAD_USAGE,
        ("--top is -1",),
    ),
    Case(
        "curate-not-dataset",
        argv("curate", plain_folder, "--max-nodata", 0.5),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "curate-report-under-proc",
        argv("curate", ds, "--max-nodata", 0.5, "--report", PROC_OUT / "blocks.csv"),
        BAD_DATA,
        ("cannot write --report", str(PROC_OUT)),
    ),
    Case(
        "curate-report-is-folder",
        argv("curate", ds, "--max-nodata", 0.5, "--report", in_ds("sat")),
        BAD_DATA,
        ("--report", "is a folder"),
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
