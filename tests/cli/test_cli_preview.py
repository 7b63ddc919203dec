"""preview: bad input (one error line, nothing written)."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    PROC_OUT,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    geotiff,
    plain_folder,
    run_case,
    tile_ok,
)

COMMANDS = ("preview",)


def _preview(*extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        ds = ctx.tmp / "ds"
        tile_ok(geotiff(ctx, size=512), ds)
        if "--out" not in extra:
            extra_out: tuple[object, ...] = ("--out", ctx.tmp / "p.png")
        else:
            extra_out = ()
        return ["preview", ds, *extra, *extra_out]

    return setup


CASES = [
    Case("preview-bad-block", _preview("--block", "x"), BAD_USAGE, ("is not X,Y",)),
    Case("preview-not-png", _preview("--out", "p.jpg"), BAD_USAGE, ("not a .png path",)),
    Case(
        "preview-no-such-block",
        argv("preview", ds, "--block", "9,9", "--out", at("p.png")),
        BAD_DATA,
        ("no samples in city 'm1bc' block (9, 9)",),
    ),
    Case(
        "preview-unknown-city",
        argv("preview", ds, "--city", "zz9", "--out", at("p.png")),
        BAD_DATA,
        ("city 'zz9'",),
    ),
    Case(
        "preview-poses-negative",
        argv("preview", ds, "--poses", -1, "--out", at("p.png")),
        BAD_USAGE,
        ("--poses is -1",),
    ),
    Case(
        "preview-weather-unknown-sample",
        argv("preview", ds, "--weather", "--sample", "nope", "--out", at("w.png")),
        BAD_DATA,
        ("no sample 'nope'",),
    ),
    Case(
        "preview-not-dataset",
        argv("preview", plain_folder, "--out", at("p.png")),
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case(
        "preview-out-under-proc",
        argv("preview", ds, "--out", PROC_OUT / "p.png"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
