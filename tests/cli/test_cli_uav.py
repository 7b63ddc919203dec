"""render, attach-uav, export-poses and preview-uav: bad input (one error line, nothing
written).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    IMAGE_READ,
    NOT_DATASET,
    PROC_OUT,
    TOO_LARGE,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    corrupt_tif,
    ds,
    ds_low_memory,
    in_ds,
    inputs,
    plain_folder,
    random_bytes,
    run_case,
    write,
)

COMMANDS = ("render", "attach-uav", "export-poses", "preview-uav")


def uav_folder(ctx: Ctx) -> Path:
    """``inputs/uav`` holding one good image named after a sample ({sample_id}.jpg)."""
    folder = inputs(ctx) / "uav"
    folder.mkdir(exist_ok=True)
    sid = "m1bc_b00_00_s000"
    shutil.copy2(ctx.dataset() / "sat" / "m1bc" / "m1bc_b00_00" / f"{sid}.jpg", folder)
    return folder


def bad_uav_folder(ctx: Ctx) -> Path:
    """``inputs/uav`` holding one undecodable 'image' named after a sample."""
    folder = inputs(ctx) / "uav"
    random_bytes(folder / "m1bc_b00_00_s000.jpg", 3000)
    return folder


CASES = [
    Case("render-too-large", argv("render", ds_low_memory), BAD_DATA, TOO_LARGE),
    # ---- render
    Case(
        "render-view-sat",
        argv("render", ds, "--view", "sat"),
        BAD_USAGE,
        ("--view 'sat' cannot be rendered",),
    ),
    Case(
        "render-tilt-swapped",
        argv("render", ds, "--tilt", "30,0"),
        BAD_USAGE,
        ("--tilt '30,0' has MIN above MAX",),
    ),
    Case(
        "render-tilt-not-range",
        argv("render", ds, "--tilt", "steep"),
        BAD_USAGE,
        ("--tilt 'steep' is not MIN,MAX",),
    ),
    Case(
        "render-tilt-90",
        argv("render", ds, "--tilt", "0,90"),
        BAD_USAGE,
        ("must lie in [0, 60] degrees",),
    ),
    Case(
        "render-height-negative",
        argv("render", ds, "--height", -1),
        BAD_USAGE,
        ("--height -1.0 must be positive",),
    ),
    Case(
        "render-seed-offset-negative",
        argv("render", ds, "--seed-offset", -1),
        BAD_USAGE,
        ("--seed-offset -1 must be 0 or more",),
    ),
    Case(
        "render-unknown-city",
        argv("render", ds, "--city", "zz9"),
        BAD_USAGE,
        ("no samples of city 'zz9'",),
    ),
    Case(
        "render-dsm-without-city",
        argv("render", ds, "--dsm", at("inputs/dsm.tif")),
        BAD_USAGE,
        ("does not name its city",),
    ),
    Case(
        "render-dsm-missing",
        argv("render", ds, "--city", "m1bc", "--dsm", "m1bc=none.tif"),
        BAD_DATA,
        ("cannot read image", "none.tif"),
    ),
    Case(
        "render-dsm-corrupt",
        argv("render", ds, "--city", "m1bc", "--dsm", lambda c: f"m1bc={corrupt_tif(c)}"),
        BAD_DATA,
        IMAGE_READ,
    ),
    Case("render-not-dataset", argv("render", plain_folder), BAD_DATA, NOT_DATASET),
    # ---- attach-uav
    Case(
        "attach-uav-from-missing",
        argv("attach-uav", ds, "--from", at("inputs/none")),
        BAD_USAGE,
        ("is not a folder",),
    ),
    Case(
        "attach-uav-bad-fit",
        argv("attach-uav", ds, "--from", uav_folder, "--fit", "stretch"),
        BAD_USAGE,
        ("--fit 'stretch' is unknown",),
    ),
    Case(
        "attach-uav-undecodable",
        argv("attach-uav", ds, "--from", bad_uav_folder),
        BAD_DATA,
        ("could be attached", "not a decodable JPEG/PNG"),
    ),
    Case(
        "attach-uav-poses-missing-columns",
        argv(
            "attach-uav",
            ds,
            "--from",
            uav_folder,
            "--poses",
            write("poses.csv", "file,lon\na.jpg,1\n"),
        ),
        BAD_USAGE,
        ("lacks column(s) heading, lat",),
    ),
    Case(
        "attach-uav-tolerance-negative",
        argv("attach-uav", ds, "--from", uav_folder, "--tolerance-m", -1),
        BAD_USAGE,
        ("tolerances must be positive",),
    ),
    Case(
        "attach-uav-not-dataset",
        argv("attach-uav", plain_folder, "--from", uav_folder),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "attach-uav-report-under-proc",
        argv("attach-uav", ds, "--from", uav_folder, "--report", PROC_OUT / "r.json"),
        BAD_DATA,
        ("cannot write --report", str(PROC_OUT)),
    ),
    Case(
        "attach-uav-report-is-folder",
        argv("attach-uav", ds, "--from", uav_folder, "--report", in_ds("sat")),
        BAD_DATA,
        ("--report", "is a folder"),
    ),
    # ---- export-poses
    Case(
        "export-poses-bad-format",
        argv("export-poses", ds, "--format", "gpx", "--out", at("p.gpx")),
        BAD_USAGE,
        ("--format 'gpx' is unknown",),
    ),
    Case(
        "export-poses-bad-altitude-mode",
        argv("export-poses", ds, "--altitude-mode", "sideways", "--out", at("p.kml")),
        BAD_USAGE,
        ("--altitude-mode 'sideways' is unknown",),
    ),
    Case(
        "export-poses-out-is-folder",
        argv("export-poses", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("is a folder",),
    ),
    Case(
        "export-poses-out-under-proc",
        argv("export-poses", ds, "--out", PROC_OUT / "p.kml"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    Case(
        "export-poses-unknown-split",
        argv("export-poses", ds, "--split", "bogus", "--out", at("p.kml")),
        BAD_DATA,
        ("has no samples to export",),
    ),
    Case(
        "export-poses-unknown-city",
        argv("export-poses", ds, "--city", "zz9", "--out", at("p.kml")),
        BAD_DATA,
        ("has no samples to export",),
    ),
    Case(
        "export-poses-not-dataset",
        argv("export-poses", plain_folder, "--out", at("p.kml")),
        BAD_DATA,
        NOT_DATASET,
    ),
    # ---- preview-uav
    Case(
        "preview-uav-n-0",
        argv("preview-uav", ds, "--n", 0, "--out", at("u.png")),
        BAD_USAGE,
        ("--n is 0",),
    ),
    Case(
        "preview-uav-unknown-sample",
        argv("preview-uav", ds, "--sample", "nope", "--out", at("u.png")),
        BAD_DATA,
        ("sample 'nope' has no UAV view",),
    ),
    Case(
        "preview-uav-not-png",
        argv("preview-uav", ds, "--out", at("u.jpg")),
        BAD_USAGE,
        ("not a .png path",),
    ),
    Case(
        "preview-uav-not-dataset",
        argv("preview-uav", plain_folder, "--out", at("u.png")),
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case(
        "preview-uav-out-under-proc",
        argv("preview-uav", ds, "--out", PROC_OUT / "u.png"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
