"""Training: the loss decreases, a run folder is written and resumes, every training option runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

torch = pytest.importorskip("torch")

from bearing_data.model import (  # noqa: E402
    BearingDataset,
    SampleTable,
    bearing_loss,
    build_model,
    config_from_dict,
    train,
)

torch.set_num_threads(2)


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
