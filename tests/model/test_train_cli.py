"""Training, resuming, predicting, the feature table, the localizer and the commands.

The predict -> evaluate round trip goes through the CLI, as a user would run it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

torch = pytest.importorskip("torch")

from bearing_data.cli import app  # noqa: E402
from bearing_data.evaluation import EvalDataset, make_localizer  # noqa: E402
from bearing_data.geometry import BlockIndex  # noqa: E402
from bearing_data.model import (  # noqa: E402
    BearingDataset,
    FeatureTable,
    SampleTable,
    bearing_loss,
    block_tile_ids,
    build_model,
    config_from_dict,
    load_run,
    model_info,
    predict_table,
    train,
)

torch.set_num_threads(2)


def ok(*args: object) -> Any:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def test_two_training_steps_decrease_the_loss(
    tiny_dataset: Path, tiny_config: dict[str, Any]
) -> None:
    torch.manual_seed(0)
    cfg = config_from_dict(tiny_config)
    ds = BearingDataset(SampleTable.from_source(tiny_dataset, "train"), 32)
    model = build_model(cfg.model).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    batch = ds.__getitems__(list(range(8)))

    def loss() -> Any:
        pos, head = model(batch["query"], batch["tiles"], batch["tile_index"])
        return bearing_loss(pos, head, batch["position"], batch["heading"])[0]

    before = float(loss().detach())
    for _ in range(2):
        opt.zero_grad()
        loss().backward()
        opt.step()
    assert float(loss().detach()) < before


def test_train_writes_the_run_and_resumes(
    tiny_dataset: Path, tiny_config: dict[str, Any], tmp_path: Path
) -> None:
    tiny_config["train"].update(max_steps=2, val_every=2, epochs=3)
    run = tmp_path / "run"
    res = train(tiny_dataset, config_from_dict(tiny_config), run)
    assert res.steps == 2 and res.stop_reason == "max_steps"
    for name in ("config.yaml", "last.pt", "best.pt", "metrics.csv", "metrics.json", "loss.png"):
        assert (run / name).is_file(), name
    metrics = pd.read_csv(run / "metrics.csv")
    assert set(metrics["kind"]) == {"train", "val"}
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["model"]["backbone"] == "tiny" and saved["train"]["max_steps"] == 2
    with pytest.raises(Exception, match="already holds a run"):
        train(tiny_dataset, config_from_dict(tiny_config), run)
    tiny_config["train"]["max_steps"] = 4
    res2 = train(tiny_dataset, config_from_dict(tiny_config), run, resume=True)
    assert res2.steps == 4
    summary = json.loads((run / "metrics.json").read_text())["summary"]
    assert summary["steps"] == 4
    steps = [r["step"] for r in json.loads((run / "metrics.json").read_text())["history"]]
    assert steps == sorted(steps) and steps[0] == 1


def test_training_options_run(
    tiny_dataset: Path, tiny_config: dict[str, Any], tmp_path: Path
) -> None:
    """Warm-up, world turns, photometric jitter and the final anneal all run end to end."""
    tiny_config["train"].update(
        max_steps=4, epochs=3, warmup_steps=1, anneal_fraction=0.5, val_every=2
    )
    tiny_config["data"].update(rotate90=True, rotate90_prob=1.0, augment="gentle")
    res = train(tiny_dataset, config_from_dict(tiny_config), tmp_path / "run")
    assert res.steps == 4
    lrs = [r["lr"] for r in res.history if r["kind"] == "train"]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(0.505e-3)  # cosine, 3/4


@pytest.fixture(scope="module")
def trained_run(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run trained for 3 steps through the CLI (the tiny config with --set overrides)."""
    run = tmp_path_factory.mktemp("run") / "run"
    cfg = tmp_path_factory.mktemp("cfg") / "tiny.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {
                "model": {"backbone": "tiny", "freeze_backbone": False, "image_size": 32,
                          "tiny_channels": [8, 16], "tiny_strides": [2, 2], "clusters": 2,
                          "dim": 16, "rce_hidden": [8], "head_hidden": [16]},
                "data": {"samples_per_block": 2},
                "train": {"batch_size": 4, "epochs": 1, "lr": 1e-3, "log_every": 1},
            }
        )
    )  # fmt: skip
    ok("train", tiny_dataset, "--config", cfg, "--out", run, "--set", "train.max_steps=3")
    return run


def test_predict_evaluate_round_trip_from_the_cli(
    trained_run: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    pred = tmp_path / "pred.csv"
    ok("predict", trained_run, tiny_dataset, "--split", "test", "--out", pred)
    df = pd.read_csv(pred)
    assert list(df.columns[:5]) == ["sample_id", "x_pred", "y_pred", "cos_pred", "sin_pred"]
    meta = pd.read_csv(tiny_dataset / "metadata.csv")
    assert sorted(df["sample_id"]) == sorted(meta.loc[meta["split"] == "test", "sample_id"])
    ok("evaluate", tiny_dataset, pred, "--split", "test", "--out", tmp_path / "ev")
    report = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert report["overall"]["n"] == len(df)
    assert report["overall"]["mle_m"] is not None and report["overall"]["mhe_deg"] is not None


def test_feature_table_predictions_match_and_localizer(
    trained_run: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    feats = tmp_path / "features.npz"
    ok("features", trained_run, tiny_dataset, "--out", feats)
    table = FeatureTable.load(feats)
    assert len(table) == 9 and table.vectors.shape == (9, 32)
    assert np.allclose(np.linalg.norm(table.vectors, axis=1), 1.0, atol=1e-5)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ok("predict", trained_run, tiny_dataset, "--out", a)
    ok("predict", trained_run, tiny_dataset, "--out", b, "--features", feats)
    pa, pb = pd.read_csv(a), pd.read_csv(b)
    assert np.allclose(pa.iloc[:, 1:].to_numpy(), pb.iloc[:, 1:].to_numpy(), atol=1e-5)

    loc = make_localizer("bearing-uav", run=str(trained_run), features=str(feats))
    ds = EvalDataset(tiny_dataset)
    rows = ds.split("test")
    row = rows.iloc[0]
    ctx = ds.block_context(
        str(row["city_id"]), BlockIndex(int(row["block_x"]), int(row["block_y"]))
    )
    assert block_tile_ids(ctx) == [
        t.name(ctx.city_id) for t in ds.city(ctx.city_id).grid.block_tiles(ctx.block)
    ]
    from bearing_data.io.codecs import read_image

    p = loc.predict(read_image(tiny_dataset / str(row["target_path"])), ctx)
    ref = pa.set_index("sample_id").loc[str(row["sample_id"])]
    assert np.allclose([p.x, p.y, p.cos, p.sin], ref[["x_pred", "y_pred", "cos_pred", "sin_pred"]],
                       atol=1e-4)  # fmt: skip
    no_table = make_localizer("bearing-uav", run=str(trained_run))  # tiles encoded on the fly
    q = no_table.predict(read_image(tiny_dataset / str(row["target_path"])), ctx)
    assert np.allclose([q.x, q.y], [p.x, p.y], atol=1e-4)


def test_predict_table_uses_the_run_config(trained_run: Path, tiny_dataset: Path) -> None:
    loaded = load_run(trained_run)
    df, seconds = predict_table(loaded, SampleTable.from_source(tiny_dataset, "val"))
    assert len(df) == 6 and seconds > 0 and {"psg_x", "psg_y"} <= set(df.columns)


def test_model_info_reports_the_table4_columns(tiny_config: dict[str, Any], tmp_path: Path) -> None:
    info = model_info(config_from_dict(tiny_config).model, image_size=64, repeat=3)
    assert info.params > 0 and info.size_mb > 0 and info.step_ms > 0
    assert 0 < info.gflops_step < info.gflops_forward
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(tiny_config))
    out = ok("model-info", "--config", cfg, "--image-size", 32, "--repeat", 2, "--json",
             tmp_path / "i.json")  # fmt: skip
    assert json.loads((tmp_path / "i.json").read_text())["params"] == info.params
    assert "GFLOPs" in out.output


def test_cli_errors_are_one_line(tiny_dataset: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("model: {clusterz: 4}\n")
    result = CliRunner().invoke(app, ["train", str(tiny_dataset), "--config", str(cfg),
                                      "--out", str(tmp_path / "r")])  # fmt: skip
    assert result.exit_code == 2
    assert "model.clusterz' is unknown" in result.output
    result = CliRunner().invoke(app, ["predict", str(tmp_path / "none"), str(tiny_dataset),
                                      "--out", str(tmp_path / "p.csv")])  # fmt: skip
    assert result.exit_code == 1 and "has no best.pt" in result.output


def test_package_without_torch_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "from bearing_data.errors import MissingDependencyError\n"
        "try:\n    import bearing_data.model\nexcept MissingDependencyError as e:\n"
        "    print(e)\n"
        "import bearing_data.cli.app\n"  # the CLI imports without torch
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "bearing-data[model]" in out.stdout
