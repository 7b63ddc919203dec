"""croissant and stac: good input writes the documents; bad input gives one error line and
leaves nothing behind (a link out of the dataset or a '..' path included)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bearing_data import layout
from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    ESCAPES,
    NOT_DATASET,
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
    ok,
    plain_folder,
    run_case,
)

COMMANDS = ("croissant", "stac")


def _stac_not_empty(ctx: Ctx) -> list[object]:
    out = ctx.tmp / "cat"
    out.mkdir()
    (out / "keep.txt").write_text("x\n")
    return ["stac", ds(ctx), "--out", out]


CASES = [
    Case("croissant-not-dataset", argv("croissant", plain_folder), BAD_DATA, NOT_DATASET),
    Case(
        "croissant-bad-license",
        argv("croissant", ds, "--license", "CC BY"),
        BAD_USAGE,
        ("--license 'CC BY'",),
    ),
    Case(
        "croissant-out-is-folder",
        argv("croissant", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("is a folder",),
    ),
    Case(
        "croissant-out-under-proc",
        argv("croissant", ds, "--out", PROC_OUT / "c.json"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    *(
        Case(f"croissant-escape-{kind}", argv("croissant", make), BAD_DATA, ESCAPES)
        for kind, make in (("link", ds_link_out), ("dotdot", ds_dotdot))
    ),
    Case("stac-not-dataset", argv("stac", plain_folder, "--out", at("cat")), BAD_DATA, NOT_DATASET),
    Case(
        "stac-out-inside-dataset",
        argv("stac", ds, "--out", in_ds("stac")),
        BAD_DATA,
        ("is inside the dataset",),
    ),
    Case("stac-out-not-empty", _stac_not_empty, BAD_DATA, ("is not empty",)),
    Case(
        "stac-bad-license",
        argv("stac", ds, "--out", at("cat"), "--license", "Free!"),
        BAD_USAGE,
        ("--license 'Free!'",),
    ),
    Case("stac-out-under-proc", argv("stac", ds, "--out", PROC_OUT), BAD_DATA, CANNOT_WRITE),
    *(
        Case(f"stac-escape-{kind}", argv("stac", make, "--out", at("cat")), BAD_DATA, ESCAPES)
        for kind, make in (("link", ds_link_out), ("dotdot", ds_dotdot))
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)


def test_croissant_and_stac_write(case_ctx: Ctx) -> None:
    root = case_ctx.dataset()
    result = ok("croissant", root, "--license", "cc-by-4.0")
    assert "record sets splits, cities, samples" in " ".join(result.output.split())
    doc = json.loads((root / layout.CROISSANT).read_text())
    assert doc["license"] == "cc-by-4.0"
    ok("validate", root)  # croissant.json in the root is not a finding
    out = case_ctx.tmp / "cat"
    result = ok("stac", root, "--out", out)
    assert "1 city item(s), 1 split-region item(s)" in " ".join(result.output.split())
    assert json.loads((out / "collection.json").read_text())["type"] == "Collection"
    assert not list(Path(out).rglob(".bearing-*"))
