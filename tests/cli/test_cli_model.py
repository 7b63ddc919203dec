"""train, predict, features and model-info: bad input (one error line, nothing written);
skipped without torch.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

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
    in_ds,
    plain_folder,
    run_case,
    write,
)

COMMANDS = ("train", "predict", "features", "model-info")
MODEL_TINY = Path(__file__).resolve().parents[2] / "recipes" / "model-tiny.yaml"
TORCH = ("torch",)


def _model_config(extra: str) -> Callable[[Ctx], Path]:
    """recipes/model-tiny.yaml with ``extra`` appended (a YAML fragment)."""
    return write("model.yaml", MODEL_TINY.read_text() + extra)


CASES = [
    # ---- train
    Case(
        "train-unknown-config-key",
        argv("train", ds, "--config", _model_config("colour: red\n"), "--out", at("run")),
        BAD_USAGE,
        ("'colour'",),
        TORCH,
    ),
    Case(
        "train-unknown-model-key",
        argv("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "model.colour=1"),
        BAD_USAGE,
        ("config key 'model.colour' is unknown",),
        TORCH,
    ),
    Case(
        "train-config-invalid-yaml",
        argv(
            "train", ds, "--config", write("model.yaml", "model: [unclosed\n"), "--out", at("run")
        ),
        BAD_USAGE,
        ("is not valid YAML",),
        TORCH,
    ),
    Case(
        "train-config-missing",
        argv("train", ds, "--config", at("inputs/none.yaml"), "--out", at("run")),
        BAD_USAGE,
        ("none.yaml' does not exist",),
        TORCH,
    ),
    Case(
        "train-set-not-key-value",
        argv("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "nonsense"),
        BAD_USAGE,
        ("--set 'nonsense' is not SECTION.KEY=VALUE",),
        TORCH,
    ),
    Case(
        "train-set-bad-value",
        argv("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "train.lr=abc"),
        BAD_USAGE,
        ("config key 'train.lr' is 'abc'",),
        TORCH,
    ),
    Case(
        "train-bad-device",
        argv("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--device", "tpu"),
        BAD_USAGE,
        ("'train.device' is 'tpu'",),
        TORCH,
    ),
    Case(
        "train-out-is-file",
        argv("train", ds, "--config", MODEL_TINY, "--out", in_ds("tiles.csv")),
        BAD_DATA,
        ("tiles.csv' is a file",),
        TORCH,
    ),
    Case(
        "train-resume-without-run",
        argv("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--resume"),
        BAD_DATA,
        ("has no last.pt to resume from",),
        TORCH,
    ),
    Case(
        "train-not-dataset",
        argv("train", plain_folder, "--config", MODEL_TINY, "--out", at("run")),
        BAD_DATA,
        NOT_DATASET,
        TORCH,
    ),
    # ---- predict
    Case(
        "predict-missing-run",
        argv("predict", at("no-run"), ds, "--out", at("pred.csv")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "predict-dataset-as-run",
        argv("predict", ds, ds, "--out", at("pred.csv")),
        BAD_DATA,
        ("has no best.pt",),
        TORCH,
    ),
    Case(
        "predict-bad-checkpoint",
        argv("predict", at("no-run"), ds, "--out", at("pred.csv"), "--checkpoint", "middle"),
        BAD_USAGE,
        ("--checkpoint 'middle' is unknown",),
        TORCH,
    ),
    Case(
        "predict-threads-negative",
        argv("predict", at("no-run"), ds, "--out", at("pred.csv"), "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
        TORCH,
    ),
    Case(
        "predict-out-under-proc",
        argv("predict", at("no-run"), ds, "--out", PROC_OUT / "pred.csv"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    # ---- features
    Case(
        "features-out-under-proc",
        argv("features", at("no-run"), ds, "--out", PROC_OUT / "f.npz"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    Case(
        "features-missing-run",
        argv("features", at("no-run"), ds, "--out", at("f.npz")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "features-bad-checkpoint",
        argv("features", at("no-run"), ds, "--checkpoint", "middle"),
        BAD_USAGE,
        ("--checkpoint 'middle' is unknown",),
        TORCH,
    ),
    Case(
        "features-threads-negative",
        argv("features", at("no-run"), ds, "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
        TORCH,
    ),
    # ---- model-info
    Case(
        "model-info-json-under-proc",
        argv("model-info", "--config", _model_config(""), "--json", PROC_OUT / "i.json"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    Case(
        "model-info-unknown-config-key",
        argv("model-info", "--config", _model_config("colour: red\n")),
        BAD_USAGE,
        ("'colour'",),
        TORCH,
    ),
    Case(
        "model-info-config-invalid-yaml",
        argv("model-info", "--config", write("model.yaml", "model: [unclosed\n")),
        BAD_USAGE,
        ("is not valid YAML",),
        TORCH,
    ),
    Case(
        "model-info-neither-config-nor-run",
        argv("model-info"),
        BAD_USAGE,
        ("exactly one of --config and --run",),
        TORCH,
    ),
    Case(
        "model-info-config-and-run",
        argv("model-info", "--config", MODEL_TINY, "--run", at("no-run")),
        BAD_USAGE,
        ("exactly one of --config and --run",),
        TORCH,
    ),
    Case(
        "model-info-missing-run",
        argv("model-info", "--run", at("no-run")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "model-info-image-size-0",
        argv("model-info", "--config", MODEL_TINY, "--image-size", 0),
        BAD_USAGE,
        ("--image-size 0 is too small",),
        TORCH,
    ),
    Case(
        "model-info-threads-0",
        argv("model-info", "--config", MODEL_TINY, "--threads", 0),
        BAD_USAGE,
        ("--threads is 0",),
        TORCH,
    ),
    Case(
        "model-info-bad-device",
        argv("model-info", "--config", MODEL_TINY, "--device", "tpu"),
        BAD_USAGE,
        ("device 'tpu' is unknown",),
        TORCH,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
