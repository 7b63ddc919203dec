"""The model commands: model-info's figures, one-line errors, the package without torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

torch = pytest.importorskip("torch")

from bearing_data.cli import app  # noqa: E402
from bearing_data.model import (  # noqa: E402
    config_from_dict,
    model_info,
)

from .conftest import ok  # noqa: E402

torch.set_num_threads(2)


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


def test_measure_model_checks_its_inputs(tmp_path: Path) -> None:
    from bearing_data.errors import ParameterError
    from bearing_data.model.commands import measure_model

    with pytest.raises(ParameterError, match="exactly one of --config and --run"):
        measure_model()
    with pytest.raises(ParameterError, match="--set needs --config"):
        measure_model(run=tmp_path, overrides=["train.lr=1"])
