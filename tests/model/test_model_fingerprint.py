"""A checkpoint records the dataset/split fingerprint; predict, features, baseline, benchmark
and resume refuse a dataset re-split since (one line, both fingerprints, nothing written)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

torch = pytest.importorskip("torch")

from bearing_data.cli import app  # noqa: E402
from bearing_data.errors import DatasetError  # noqa: E402
from bearing_data.evaluation import run_benchmark  # noqa: E402
from bearing_data.schemas import validator  # noqa: E402
from bearing_data.splits import dataset_fingerprint, parse_ratios, split_dataset  # noqa: E402

from .conftest import ok  # noqa: E402


def _refused(args: list[object], *fingerprints: str) -> str:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 1, result.output
    line = result.output.strip()
    assert "\n" not in line and "Traceback" not in line
    for fp in fingerprints:
        assert fp[:12] in line
    assert "retrain" in line.lower()
    return line


@pytest.fixture
def copied(tiny_dataset: Path, tmp_path: Path) -> Path:
    """The session's dataset copied to another folder (same recipe, same split)."""
    dst = tmp_path / "copy"
    shutil.copytree(tiny_dataset, dst)
    return dst


def test_the_run_records_the_fingerprint(trained_run: Path, tiny_dataset: Path) -> None:
    fp = dataset_fingerprint(tiny_dataset)
    assert fp is not None
    record = json.loads((trained_run / "fingerprint.json").read_text())
    assert record == fp.to_dict()
    assert list(validator("fingerprint").iter_errors(record)) == []
    for name in ("best.pt", "last.pt"):
        state = torch.load(trained_run / name, map_location="cpu", weights_only=False)
        assert state["dataset_fingerprint"]["fingerprint"] == fp.fingerprint
    summary = json.loads((trained_run / "metrics.json").read_text())["summary"]
    assert summary["dataset_fingerprint"] == fp.fingerprint


def test_resplit_with_another_seed_is_refused_same_split_accepted(
    trained_run: Path, tiny_dataset: Path, copied: Path, tmp_path: Path
) -> None:
    trained = dataset_fingerprint(tiny_dataset)
    assert trained is not None
    ok("predict", trained_run, copied, "--split", "val", "--out", tmp_path / "ok.csv")
    ok("split", copied, "--strategy", "block", "--ratios", "0.5,0.25,0.25", "--seed", "2")
    now = dataset_fingerprint(copied)
    assert now is not None and now.fingerprint != trained.fingerprint
    pred = tmp_path / "p.csv"
    line = _refused(["predict", trained_run, copied, "--out", pred], trained.fingerprint,
                    now.fingerprint)  # fmt: skip
    assert "--seed 1" in line and "--strategy block" in line
    assert not pred.exists()
    feats = tmp_path / "f.npz"
    _refused(["features", trained_run, copied, "--out", feats], trained.fingerprint)
    assert not feats.exists()
    base = tmp_path / "b.csv"
    _refused(["baseline", "bearing-uav", copied, "--param", f"run={trained_run}", "--out", base],
             trained.fingerprint)  # fmt: skip
    assert not base.exists()
    bench = tmp_path / "bench"  # benchmark's CLI takes no localizer parameters: the library
    with pytest.raises(DatasetError, match=trained.short):
        run_benchmark(copied, "val", methods=["bearing-uav"], n_routes=1, out_dir=bench,
                      params={"bearing-uav": {"run": str(trained_run)}})  # fmt: skip
    assert not bench.exists()
    # the fix the message gives: re-split with the recorded options
    ok("split", copied, "--strategy", "block", "--ratios", "0.5,0.25,0.25", "--seed", "1")
    ok("predict", trained_run, copied, "--split", "test", "--out", pred)
    assert pred.is_file()


def test_resume_on_a_resplit_dataset_is_refused(
    trained_run: Path, copied: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    split_dataset(copied, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=3)
    _refused(["train", copied, "--config", run / "config.yaml", "--out", run, "--resume",
              "--set", "train.max_steps=5"])  # fmt: skip


def test_a_checkpoint_without_a_fingerprint_is_refused(
    trained_run: Path, copied: Path, tmp_path: Path
) -> None:
    state = torch.load(trained_run / "best.pt", map_location="cpu", weights_only=False)
    del state["dataset_fingerprint"]
    old = tmp_path / "old.pt"
    torch.save(state, old)
    result = CliRunner().invoke(app, ["predict", str(old), str(copied), "--out",
                                      str(tmp_path / "p.csv")])  # fmt: skip
    assert result.exit_code == 1
    assert "records no dataset/split fingerprint" in result.output
    assert "retrain it" in result.output.lower() and not (tmp_path / "p.csv").exists()
