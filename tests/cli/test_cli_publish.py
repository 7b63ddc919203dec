"""publish: bad input (one error line, nothing written); never the network: every case runs
with --dry-run, or without a token anywhere.
"""

from __future__ import annotations

import pytest

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    CANNOT_WRITE,
    ESCAPES,
    NOT_DATASET,
    PROC_OUT,
    TOO_LARGE,
    Case,
    Ctx,
    argv,
    at,
    case_id,
    ds,
    ds_dotdot,
    ds_link_out,
    ds_low_disk,
    in_ds,
    plain_folder,
    run_case,
)

COMMANDS = ("publish",)
PUBLISH = ("pyarrow", "huggingface_hub")
STAGE_ONLY = ("--repo-id", "a/b", "--dry-run", "--out", at("hub"))
FORCE, IMAGEFOLDER = ("--force",), ("--format", "imagefolder")


def _publish_no_token(ctx: Ctx) -> list[object]:
    """No token anywhere (environment, login file); no --dry-run, so publish must refuse."""
    import huggingface_hub.constants as hub_constants  # before the environment changes

    mp = ctx.monkeypatch
    for var in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_OIDC_RESOURCE"):
        mp.delenv(var, raising=False)
    elsewhere = ctx.tmp.parent / f"{ctx.tmp.name}-hf"  # outside the snapshot, never created
    mp.setenv("HF_HOME", str(elsewhere))
    mp.setenv("HF_TOKEN_PATH", str(elsewhere / "token"))
    mp.setenv("HF_HUB_OFFLINE", "1")
    mp.setattr(hub_constants, "HF_TOKEN_PATH", str(elsewhere / "token"))
    return ["publish", ctx.dataset(), "--repo-id", "my-org/bearing-test", "--out", at("hub")(ctx)]


CASES = [
    # ---- publish (never the network: --dry-run, or no token anywhere)
    Case(
        "publish-bad-repo-id",
        argv("publish", ds, "--repo-id", "not-a-repo", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--repo-id 'not-a-repo' is not of the form OWNER/NAME",),
    ),
    Case(
        "publish-bad-format",
        argv("publish", ds, "--repo-id", "a/b", "--format", "zip", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--format 'zip' is unknown",),
    ),
    Case(
        "publish-bad-tiles",
        argv("publish", ds, "--repo-id", "a/b", "--tiles", "side", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--tiles 'side' is unknown",),
    ),
    Case(
        "publish-max-shard-0",
        argv(
            "publish", ds, "--repo-id", "a/b", "--max-shard-mb", 0, "--dry-run", "--out", at("hub")
        ),
        BAD_USAGE,
        ("--max-shard-mb is 0.0",),
    ),
    Case(
        "publish-not-dataset",
        argv("publish", plain_folder, "--repo-id", "a/b", "--dry-run", "--out", at("hub")),
        BAD_DATA,
        NOT_DATASET,
        PUBLISH,
    ),
    Case(
        "publish-out-inside-dataset",
        argv("publish", ds, "--repo-id", "a/b", "--dry-run", "--out", in_ds("hub")),
        BAD_DATA,
        ("is inside the dataset",),
        PUBLISH,
    ),
    Case(
        "publish-out-under-proc",
        argv("publish", ds, "--repo-id", "a/b", "--dry-run", "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
        PUBLISH,
    ),
    # ---- a file outside the dataset never leaves, --force or not (it overrides findings only)
    *(
        Case(
            f"publish-escape-{kind}{'-force' * force}{'-imagefolder' * folder}",
            argv("publish", make, *STAGE_ONLY, *FORCE[:force], *IMAGEFOLDER[: 2 * folder]),
            BAD_DATA,
            ESCAPES,
            PUBLISH,
        )
        for kind, make in (("link", ds_link_out), ("dotdot", ds_dotdot))
        for force, folder in ((False, False), (True, False), (True, True))
    ),
    Case(
        "publish-too-large",
        argv("publish", ds_low_disk, *STAGE_ONLY, "--force"),
        BAD_DATA,
        (*TOO_LARGE, "1.0 kB free on", "hub"),
        PUBLISH,
    ),
    Case(
        "publish-no-token",
        _publish_no_token,
        BAD_DATA,
        ("no Hugging Face token found", "--dry-run"),
        PUBLISH,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
