"""The honest protocol at a tiny size: candidates chosen on val, test scored once, the guard."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

pytest.importorskip("torch")

from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.model.protocol import (
    Candidate,
    ProtocolOptions,
    read_candidates,
    run_protocol,
)
from bearing_data.schemas import validator
from bearing_data.splits import dataset_fingerprint, parse_ratios, split_dataset


def _options(tmp_path: Path, tiny_config: dict[str, Any]) -> ProtocolOptions:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(tiny_config))
    return ProtocolOptions(
        config=cfg,
        candidates=(
            Candidate("a", ("train.lr=0.001",)),
            Candidate("b", ("train.lr=0.003", "train.warmup_steps=1")),
        ),
        steps=2,
        baselines=("m2t-oracle",),
        n_routes=1,
    )


def test_protocol_chooses_on_val_and_scores_test_once(
    tiny_dataset: Path, tiny_config: dict[str, Any], tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    shutil.copytree(tiny_dataset, ds)
    opts = _options(tmp_path, tiny_config)
    out = tmp_path / "honest"
    doc = run_protocol(ds, out, opts)
    on_disk = json.loads((out / "protocol.json").read_text())
    assert on_disk == json.loads(json.dumps(doc))
    assert list(validator("protocol").iter_errors(on_disk)) == []
    assert list(validator("fingerprint").iter_errors(on_disk["fingerprint"])) == []
    fp = dataset_fingerprint(ds)
    assert fp is not None and on_disk["fingerprint"]["fingerprint"] == fp.fingerprint
    vals = {c["name"]: c["val"] for c in on_disk["candidates"]}
    assert set(vals) == {"a", "b"} and all(v["n"] == 6 for v in vals.values())  # all val samples
    # the chosen one has the lowest val MLE (independently: from each candidate's val report)
    mle = {
        n: json.loads((out / "candidates" / n / "val" / "evaluation.json").read_text())[
            "overall"]["mle_m"]
        for n in vals
    }  # fmt: skip
    assert on_disk["choice"]["chosen"] == min(mle, key=lambda n: (round(mle[n], 2), n))
    assert all(c["training"]["steps"] == 2 for c in on_disk["candidates"])  # same budget
    test = on_disk["test"]
    assert test["scorings"] == 1 and test["scored_once"] and test["status"] == "scored"
    bench = json.loads((out / test["benchmark"]).read_text())
    assert bench["split"] == "test" and [m["method"] for m in bench["methods"]] == [
        "m2t-oracle", "bearing-uav"]  # fmt: skip
    md = (out / "protocol.md").read_text()
    assert "all numbers on VAL" in md and "scored once" in md

    # the guard: test is not scored a second time without --rescore-test, nothing changes
    before = (out / "protocol.json").read_bytes()
    with pytest.raises(OutputPathError, match="has scored test already"):
        run_protocol(ds, out, opts)
    assert (out / "protocol.json").read_bytes() == before
    again = run_protocol(ds, out, opts, rescore_test=True)  # runs reused, the rescoring recorded
    assert again["test"]["scorings"] == 2 and not again["test"]["scored_once"]
    assert "2 times (--rescore-test)" in (out / "protocol.md").read_text()

    # a re-split dataset: the candidates' runs in the folder are refused by their fingerprint
    split_dataset(ds, strategy="block", ratios=parse_ratios("0.5,0.25,0.25"), seed=7)
    with pytest.raises(DatasetError, match=fp.short):
        run_protocol(ds, out, opts, rescore_test=True)


def test_protocol_checks_its_options(tmp_path: Path, tiny_config: dict[str, Any]) -> None:
    opts = _options(tmp_path, tiny_config)
    with pytest.raises(ParameterError, match="exactly one budget"):
        run_protocol(tmp_path, tmp_path / "o", ProtocolOptions(config=opts.config))
    with pytest.raises(ParameterError, match="--rule 'best' is unknown"):
        run_protocol(tmp_path, tmp_path / "o", ProtocolOptions(config=opts.config, steps=1,
                                                               rule="best"))  # fmt: skip
    cands = tmp_path / "c.yaml"
    cands.write_text("paper: []\nwarm: [train.warmup_steps=5]\n")
    assert read_candidates(cands) == (
        Candidate("paper"),
        Candidate("warm", ("train.warmup_steps=5",)),
    )
    cands.write_text("- a\n")
    with pytest.raises(ParameterError, match="not a mapping"):
        read_candidates(cands)


def test_protocol_trains_and_scores_on_the_query_view(
    query_dataset: Path, tiny_config: dict[str, Any], tmp_path: Path
) -> None:
    """``data.view=query``: trained on the query-epoch patches, val and test scored on them;
    ``navigation=False`` flies no route."""
    opts = replace(
        _options(tmp_path, tiny_config),
        overrides=("data.view=query",),
        candidates=(Candidate("only"),),
        navigation=False,
    )
    out = tmp_path / "q"
    doc = run_protocol(query_dataset, out, opts)
    assert (
        list(validator("protocol").iter_errors(json.loads((out / "protocol.json").read_text())))
        == []
    )
    val = json.loads((out / "candidates" / "only" / "val" / "evaluation.json").read_text())
    n_val = int((pd.read_csv(query_dataset / "metadata.csv")["split"] == "val").sum())
    assert val["n_evaluated"] == n_val
    bench = json.loads((out / doc["test"]["benchmark"]).read_text())
    assert any("query-epoch patches" in n for n in bench["notes"])
    assert bench["routes"] == [] and all(m["navigation"] is None for m in bench["methods"])
    assert "test: no routes flown" in doc["notes"]


def test_protocol_continues_an_interrupted_candidate(
    tiny_dataset: Path, tiny_config: dict[str, Any], tmp_path: Path
) -> None:
    """A protocol stopped mid-training continues the candidate from its ``last.pt`` and ends
    with the same weights as one run straight through (not a fresh start)."""
    import torch

    tiny_config["train"] = {
        **tiny_config["train"],
        "val_every": 2,
        "threads": 1,
        "epochs": 3,
    }  # 3 steps an epoch: the run crosses an epoch
    opts = replace(
        _options(tmp_path, tiny_config), candidates=(Candidate("only"),), steps=4,
        navigation=False, threads=1,
    )  # fmt: skip

    class StopError(Exception):
        pass

    def stop_at_step_4(line: str) -> None:
        if line.startswith("val @ step 4"):
            raise StopError

    out = tmp_path / "cut"
    with pytest.raises(StopError):
        run_protocol(tiny_dataset, out, opts, log=stop_at_step_4)
    run = out / "candidates" / "only"
    summary = json.loads((run / "metrics.json").read_text())["summary"]
    assert summary["stop_reason"] == "running" and summary["steps"] == 2
    lines: list[str] = []
    doc = run_protocol(tiny_dataset, out, opts, log=lines.append)
    assert any("continuing the interrupted run from step 2" in s for s in lines)
    assert any(s.startswith("resumed at step 2") for s in lines)
    assert doc["candidates"][0]["training"]["steps"] == 4

    straight = tmp_path / "straight"
    run_protocol(tiny_dataset, straight, opts)
    for name in ("last.pt", "best.pt"):
        a = torch.load(run / name, map_location="cpu", weights_only=False)["model"]
        b = torch.load(straight / "candidates" / "only" / name, map_location="cpu",
                       weights_only=False)["model"]  # fmt: skip
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
