"""baseline, evaluate, routes, navigate and benchmark: bad input (one error line,
nothing written). Their good-input tests are in tests/evaluation/.
"""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    NOT_DATASET,
    PROC_OUT,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    garbage,
    in_ds,
    plain_folder,
    run_case,
    shared,
    write,
)

COMMANDS = ("baseline", "evaluate", "routes", "navigate", "benchmark")


CASES = [
    # ---- evaluate
    Case(
        "evaluate-missing-columns",
        argv(
            "evaluate",
            ds,
            write("pred.csv", "sample_id,foo\nm1bc_b00_00_s000,1\n"),
            "--out",
            at("ev"),
        ),
        BAD_DATA,
        ("lack column(s) x_pred, y_pred",),
    ),
    Case(
        "evaluate-compare-and-predictions",
        argv(
            "evaluate",
            ds,
            shared("pred.csv"),
            "--compare",
            shared("pred.csv"),
            shared("pred.csv"),
            "--out",
            at("ev"),
        ),
        BAD_USAGE,
        ("needs one PREDICTIONS file or --compare A B",),
    ),
    Case(
        "evaluate-compare-same-file",
        argv(
            "evaluate", ds, "--compare", shared("pred.csv"), shared("pred.csv"), "--out", at("ev")
        ),
        BAD_USAGE,
        ("--compare names", "twice"),
    ),
    Case(
        "evaluate-not-csv",
        argv("evaluate", ds, garbage("pred.csv"), "--out", at("ev")),
        BAD_DATA,
        ("cannot read predictions",),
    ),
    Case(
        "evaluate-wrong-suffix",
        argv("evaluate", ds, write("pred.txt", "hello"), "--out", at("ev")),
        BAD_USAGE,
        ("neither .csv nor .parquet",),
    ),
    Case(
        "evaluate-missing-file",
        argv("evaluate", ds, at("inputs/none.csv"), "--out", at("ev")),
        BAD_DATA,
        ("none.csv' is missing",),
    ),
    Case(
        "evaluate-split-not-covered",
        argv("evaluate", ds, shared("pred.csv"), "--split", "train", "--out", at("ev")),
        BAD_DATA,
        ("cover 0 of", "split 'train'", "--partial"),
    ),
    Case(
        "evaluate-bad-view",
        argv("evaluate", ds, shared("pred.csv"), "--view", "thermal", "--out", at("ev")),
        BAD_USAGE,
        ("--view 'thermal' is not a view",),
    ),
    Case(
        "evaluate-not-dataset",
        argv("evaluate", plain_folder, shared("pred.csv"), "--out", at("ev")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "evaluate-out-is-file",
        argv("evaluate", ds, shared("pred.csv"), "--out", in_ds("tiles.csv")),
        BAD_DATA,
        ("is a file",),
    ),
    Case(
        "evaluate-plots-under-proc",
        argv("evaluate", ds, shared("pred.csv"), "--out", at("ev"), "--plots", PROC_OUT),
        BAD_DATA,
        ("cannot write --plots", str(PROC_OUT)),
    ),
    # ---- baseline
    Case(
        "baseline-unknown-method",
        argv("baseline", "nope-method", ds, "--out", at("pred.csv")),
        BAD_USAGE,
        ("unknown localizer 'nope-method'", "oracle+noise"),
    ),
    Case(
        "baseline-param-not-a-number",
        argv("baseline", "oracle+noise", ds, "--param", "sigma_m=abc", "--out", at("pred.csv")),
        BAD_USAGE,
        ("--param sigma_m=abc is not a number",),
    ),
    Case(
        "baseline-param-not-key-value",
        argv("baseline", "oracle+noise", ds, "--out", at("pred.csv"), "--param", "sigma_m"),
        BAD_USAGE,
        ("--param 'sigma_m' is not KEY=VALUE",),
    ),
    Case(
        "baseline-unknown-param",
        argv("baseline", "oracle+noise", ds, "--out", at("pred.csv"), "--param", "foo=1"),
        BAD_USAGE,
        ("bad parameters for localizer 'oracle+noise'", "'foo'"),
    ),
    Case(
        "baseline-bad-split",
        argv("baseline", "m2t-oracle", ds, "--out", at("pred.csv"), "--split", "bogus"),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "baseline-limit-0",
        argv("baseline", "m2t-oracle", ds, "--out", at("pred.csv"), "--limit", 0),
        BAD_USAGE,
        ("--limit is 0",),
    ),
    Case(
        "baseline-out-not-csv",
        argv("baseline", "m2t-oracle", ds, "--out", at("pred.txt")),
        BAD_USAGE,
        ("neither .csv nor .parquet",),
    ),
    Case(
        "baseline-out-under-proc",
        argv("baseline", "m2t-oracle", ds, "--out", PROC_OUT / "pred.csv"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    # ---- routes
    Case(
        "routes-unknown-city",
        argv("routes", ds, "--city", "zz9", "--out", at("r.geojson")),
        BAD_DATA,
        ("has no city 'zz9'",),
    ),
    Case(
        "routes-n-negative",
        argv("routes", ds, "--n", -1, "--out", at("r.geojson")),
        BAD_USAGE,
        ("--n is -1",),
    ),
    Case(
        "routes-lengths-swapped",
        argv("routes", ds, "--min-length", 900, "--max-length", 100, "--out", at("r.geojson")),
        BAD_USAGE,
        ("min_length <= max_length",),
    ),
    Case(
        "routes-waypoints-0",
        argv("routes", ds, "--min-waypoints", 0, "--out", at("r.geojson")),
        BAD_USAGE,
        ("2 <= min_waypoints",),
    ),
    Case(
        "routes-not-dataset",
        argv("routes", plain_folder, "--out", at("r.geojson")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "routes-out-is-folder",
        argv("routes", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("--out", "is a folder"),
    ),
    Case(
        "routes-out-under-proc",
        argv("routes", ds, "--out", PROC_OUT / "r.geojson"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    Case(
        "routes-out-under-a-file",
        argv("routes", ds, "--out", in_ds("tiles.csv/r.geojson")),
        BAD_DATA,
        ("cannot write --out", "tiles.csv' is a file"),
    ),
    # ---- navigate
    Case(
        "navigate-routes-not-json",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            write("r.geojson", "{"),
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("is not JSON",),
    ),
    Case(
        "navigate-routes-missing",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            at("none.geojson"),
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("none.geojson' is missing",),
    ),
    Case(
        "navigate-no-routes-option",
        argv("navigate", ds, "--localizer", "oracle+noise", "--out", at("nav")),
        BAD_USAGE,
        ("Missing option '--routes'",),
    ),
    Case(
        "navigate-unknown-localizer",
        argv(
            "navigate",
            ds,
            "--localizer",
            "nope",
            "--routes",
            shared("routes.geojson"),
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("unknown localizer 'nope'",),
    ),
    Case(
        "navigate-bad-coords",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--coords",
            "polar",
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("--coords 'polar' is unknown",),
    ),
    Case(
        "navigate-bad-heading",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--heading",
            "sideways",
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("--heading 'sideways' is unknown",),
    ),
    Case(
        "navigate-negative-step",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--step",
            -5,
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("must be positive",),
    ),
    Case(
        "navigate-no-route-for-city",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--city",
            "zz9",
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("no route for city 'zz9'",),
    ),
    Case(
        "navigate-plots-under-proc",
        argv(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--out",
            at("nav"),
            "--plots",
            PROC_OUT,
        ),
        BAD_DATA,
        ("cannot write --plots", str(PROC_OUT)),
    ),
    # ---- benchmark
    Case(
        "benchmark-unknown-method",
        argv("benchmark", ds, "--method", "nope", "--out", at("bench")),
        BAD_USAGE,
        ("unknown localizer 'nope'",),
    ),
    Case(
        "benchmark-bad-heading",
        argv("benchmark", ds, "--heading", "sideways", "--out", at("bench")),
        BAD_USAGE,
        ("--heading 'sideways' is unknown",),
    ),
    Case(
        "benchmark-tilt-without-uav",
        argv("benchmark", ds, "--uav-tilt", 10, "--out", at("bench")),
        BAD_USAGE,
        ("--uav-tilt needs --view uav",),
    ),
    Case(
        "benchmark-bad-split",
        argv("benchmark", ds, "--split", "bogus", "--out", at("bench")),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "benchmark-limit-0",
        argv("benchmark", ds, "--limit", 0, "--out", at("bench")),
        BAD_USAGE,
        ("--limit is 0",),
    ),
    Case(
        "benchmark-n-routes-0",
        argv("benchmark", ds, "--n-routes", 0, "--out", at("bench")),
        BAD_USAGE,
        ("--n-routes is 0",),
    ),
    Case(
        "benchmark-routes-not-json",
        argv("benchmark", ds, "--routes", write("r.geojson", "{"), "--out", at("bench")),
        BAD_DATA,
        ("is not JSON",),
    ),
    Case(
        "benchmark-not-dataset",
        argv("benchmark", plain_folder, "--out", at("bench")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "benchmark-out-under-proc",
        argv("benchmark", ds, "--method", "m2t-oracle", "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
