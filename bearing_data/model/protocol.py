"""The honest protocol: every option and the checkpoint chosen on val alone, test scored once.

:func:`run_protocol` trains each candidate option set (``--set`` overrides) for the same
budget into ``OUT/candidates/NAME``; each run keeps the checkpoint of lowest val loss
(``best.pt``, :mod:`.train`); each best checkpoint is scored on VAL (predictions and
:func:`~bearing_data.evaluation.evaluate`); the candidate with the best val score by
:data:`RULES` is chosen; only then is the chosen one scored on TEST, once, with the baselines
(:func:`~bearing_data.evaluation.run_benchmark`). ``OUT/protocol.json``
(``schemas/protocol.schema.json``) records every val number, the rules, the choice and the
test score, and how many times test was scored: a second test scoring of the same ``OUT``
is refused unless ``rescore_test`` (then recorded: test no longer counts as scored once).
Every run is checked against the dataset's current split fingerprint before it is used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml

from bearing_data import __version__
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.evaluation import BASELINES, EvalDataset, evaluate, run_benchmark
from bearing_data.evaluation.reports import write_evaluation, write_predictions
from bearing_data.io.codecs import json_bytes, write_atomic
from bearing_data.splits.fingerprint import SplitFingerprint, dataset_fingerprint

from .checkpoints import check_run_dataset, load_run
from .config import Config, apply_overrides, config_to_dict, load_config
from .data import SampleTable
from .features import compute_features
from .predict import predict_table
from .train import train

__all__ = [
    "DEFAULT_CANDIDATES",
    "PROTOCOL_FORMAT",
    "RULES",
    "Candidate",
    "ProtocolOptions",
    "protocol_markdown",
    "read_candidates",
    "run_protocol",
]

PROTOCOL_FORMAT = "bearing-data-protocol/1"
PROTOCOL_FILE = "protocol.json"
#: The README's option sets: the paper's loss; with the heading warm-up; warm-up + 0.5/0.5 +
#: anneal.
WARMUP = "train.warmup_steps=1000"
#: rule name -> (metric chosen on, tie-break metric), both val, lower is better.
RULES: dict[str, tuple[str, str]] = {"mle": ("mle_m", "mhe_deg"), "mhe": ("mhe_deg", "mle_m")}
_LABELS = {"mle_m": "MLE (m)", "mhe_deg": "MHE (deg)"}


@dataclass(frozen=True)
class Candidate:
    """One option set: a name and its ``SECTION.KEY=VALUE`` overrides."""

    name: str
    overrides: tuple[str, ...] = ()


DEFAULT_CANDIDATES: tuple[Candidate, ...] = (
    Candidate("paper-loss"),
    Candidate("warmup", (WARMUP,)),
    Candidate(
        "warmup-0.5-anneal",
        (WARMUP, "train.loss_weights=[0.5,0.5]", "train.anneal_fraction=0.3"),
    ),
)


def read_candidates(path: Path) -> tuple[Candidate, ...]:
    """Candidates from a YAML mapping ``name: [SECTION.KEY=VALUE, ...]``."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"cannot read --candidates '{path}': {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise ParameterError(
            f"--candidates '{path}' is not a mapping of names to option lists",
            "write e.g. 'warmup: [train.warmup_steps=1000]'",
        )
    out = []
    for name, items in data.items():
        if not isinstance(items, list | type(None)) or not all(
            isinstance(i, str) for i in items or []
        ):
            raise ParameterError(f"candidate '{name}' is not a list of SECTION.KEY=VALUE texts")
        out.append(Candidate(str(name), tuple(items or ())))
    return tuple(out)


@dataclass(frozen=True)
class ProtocolOptions:
    """What every candidate shares: config, common overrides, the budget, the rule, sizes."""

    config: Path
    overrides: tuple[str, ...] = ()
    candidates: tuple[Candidate, ...] = DEFAULT_CANDIDATES
    minutes: float | None = None
    steps: int | None = None
    rule: str = "mle"
    val_limit: int | None = None
    test_limit: int | None = None
    n_routes: int | None = None
    baselines: Sequence[str] = BASELINES
    #: Whether the test benchmark also flies routes (False: localisation only).
    navigation: bool = True
    threads: int = 2
    notes: list[str] = field(default_factory=list)

    def check(self) -> None:
        if self.rule not in RULES:
            raise ParameterError(f"--rule '{self.rule}' is unknown", f"use {' or '.join(RULES)}")
        if not self.candidates:
            raise ParameterError("no candidates", "give at least one option set")
        names = [c.name for c in self.candidates]
        if len(set(names)) != len(names):
            raise ParameterError("candidate names repeat", "give each option set its own name")
        if (self.minutes is None) == (self.steps is None):
            raise ParameterError(
                "give exactly one budget",
                "pass --minutes M or --steps N (same for every candidate)",
            )

    def budget(self) -> list[str]:
        if self.steps is not None:
            return [f"train.max_steps={self.steps}", "train.max_minutes=0"]
        return [f"train.max_minutes={self.minutes}", "train.max_steps=0"]


def _eval_view(cfg: Config) -> str:
    """The evaluator's view of the training view (``target`` and ``sat`` are the satellite
    view), so val and test are scored on the kind of query the model was trained on."""
    return cfg.data.view if cfg.data.view in ("uav", "query") else "sat"


def _previous(out: Path) -> dict[str, Any] | None:
    import json

    path = out / PROTOCOL_FILE
    if not path.is_file():
        return None
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DatasetError(
            f"'{path}' is unreadable ({exc})", "remove it or use a new --out"
        ) from exc
    return data


def _train_candidate(
    dataset: Path, cfg: Config, run: Path, say: Callable[[str], None]
) -> dict[str, Any]:
    """Train (reuse a finished run of exactly this config, or continue an interrupted one from
    its ``last.pt``) and return its summary."""
    import json

    last = run / "last.pt"
    resume = False
    if last.is_file() and (run / "metrics.json").is_file():
        saved = torch.load(last, map_location="cpu", weights_only=False)["config"]
        summary: dict[str, Any] = json.loads((run / "metrics.json").read_text())["summary"]
        if saved != config_to_dict(cfg):
            raise OutputPathError(
                f"'{run}' holds a run of another config", "use a new --out for other options"
            )
        if summary.get("stop_reason") != "running" and (run / "best.pt").is_file():
            say(f"{run.name}: reusing the finished run")
            return summary
        resume = True
        say(f"{run.name}: continuing the interrupted run from step {summary.get('steps')}")
    result = train(dataset, cfg, run, resume=resume, overwrite=not resume, log=say)
    summary = json.loads((run / "metrics.json").read_text())["summary"]
    summary["steps"] = result.steps
    return summary


def _score_val(
    dataset: Path, ds: EvalDataset, run: Path, name: str, limit: int | None, threads: int
) -> dict[str, Any]:
    """The candidate's best checkpoint on val: predictions, evaluation, the overall metrics."""
    loaded = load_run(run, "best", threads=threads)
    check_run_dataset(loaded, dataset)
    table = SampleTable.from_source(dataset, "val", view=loaded.config.data.view)
    table = table.even_subset(limit or 0)
    preds, _ = predict_table(loaded, table)
    write_predictions(preds, run / "pred_val.csv")
    partial = len(table) < len(
        SampleTable.from_source(dataset, "val", view=loaded.config.data.view)
    )
    report = evaluate(
        ds, preds, "val", method=name, partial=partial, view=_eval_view(loaded.config)
    )
    write_evaluation(report, ds, run / "val")
    return {"metrics": report.overall.to_dict(), "intervals": report.intervals,
            "n": report.overall.n, "partial": partial}  # fmt: skip


def _key(metric: float | None) -> float:
    return math.inf if metric is None or not math.isfinite(metric) else round(metric, 2)


def _choose(candidates: list[dict[str, Any]], rule: str) -> str:
    first, second = RULES[rule]
    ranked = sorted(
        candidates,
        key=lambda c: (
            _key(c["val"]["metrics"].get(first)),
            _key(c["val"]["metrics"].get(second)),
            c["name"],
        ),
    )
    return str(ranked[0]["name"])


def rule_text(rule: str) -> str:
    """The option rule in words."""
    first, second = RULES[rule]
    return (
        f"lowest val {_LABELS[first]} of the candidate's best checkpoint (rounded to 0.01); "
        f"ties by lowest val {_LABELS[second]}, then by name"
    )


CHECKPOINT_RULE = (
    "per candidate, best.pt: the checkpoint of lowest val loss over the run's validations "
    "(train.val_limit evenly spaced val samples); test never read"
)


def _write(out: Path, doc: dict[str, Any]) -> None:
    write_atomic(out / PROTOCOL_FILE, json_bytes(doc, indent=True))
    write_atomic(out / "protocol.md", protocol_markdown(doc).encode("utf-8"))


def run_protocol(
    dataset: Path,
    out: Path,
    options: ProtocolOptions,
    *,
    rescore_test: bool = False,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Choose on val, score test once; returns the ``protocol.json`` document."""
    say = log or (lambda _s: None)
    options.check()
    previous = _previous(out)
    scorings = int((previous or {}).get("test", {}).get("scorings", 0))
    if scorings and not rescore_test:
        raise OutputPathError(
            f"'{out}' has scored test already ({scorings} time(s), {PROTOCOL_FILE})",
            "choose on val again in a new --out, or pass --rescore-test (it is recorded)",
        )
    fp: SplitFingerprint | None = dataset_fingerprint(dataset)
    if fp is None:
        raise DatasetError(
            f"'{dataset}' is not a bearing-data dataset", "the protocol needs a built, split one"
        )
    t0 = time.perf_counter()
    ds = EvalDataset(dataset)
    base = load_config(options.config)
    records: list[dict[str, Any]] = []
    for cand in options.candidates:
        cfg = apply_overrides(
            base,
            [
                *options.overrides,
                *cand.overrides,
                *options.budget(),
                f"train.threads={options.threads}",
            ],
        )
        run = out / "candidates" / cand.name
        say(f"candidate {cand.name}: {list(cand.overrides)}")
        summary = _train_candidate(dataset, cfg, run, say)
        val = _score_val(dataset, ds, run, cand.name, options.val_limit, options.threads)
        say(
            f"candidate {cand.name}: val MLE {_fmt(val['metrics']['mle_m'])} m, "
            f"MHE {_fmt(val['metrics']['mhe_deg'])} deg"
        )
        records.append({
            "name": cand.name, "overrides": list(cand.overrides),
            "run": f"candidates/{cand.name}",
            "training": {k: summary.get(k) for k in ("steps", "epochs", "elapsed_s", "stop_reason",
                                                     "train_samples", "val_samples")},
            "checkpoint": {"file": "best.pt", "step": summary.get("best_step"),
                           "val_loss": summary.get("best_val_loss")},
            "val": val,
        })  # fmt: skip
    chosen = _choose(records, options.rule)
    doc: dict[str, Any] = {
        "format": PROTOCOL_FORMAT,
        "bearing_data_version": __version__,
        "dataset": str(dataset),
        "fingerprint": fp.to_dict(),
        "config": options.config.name,
        "common_overrides": list(options.overrides),
        "budget": {"minutes": options.minutes, "steps": options.steps,
                   "same_for_every_candidate": True},
        "choice": {"split": "val", "option_rule": rule_text(options.rule), "rule": options.rule,
                   "checkpoint_rule": CHECKPOINT_RULE, "val_limit": options.val_limit,
                   "chosen": chosen},
        "candidates": records,
        "test": {"split": "test", "scorings": scorings + 1, "status": "started",
                 "scored_once": False, "candidate": chosen},
        "notes": [*options.notes, *([] if options.navigation else ["test: no routes flown"])],
    }  # fmt: skip
    _write(out, doc)  # the scoring counts from here, even if it fails
    run = out / "candidates" / chosen
    loaded = load_run(run, "best", threads=options.threads)
    check_run_dataset(loaded, dataset)
    feats = out / "test" / "features.npz"
    compute_features(loaded.model, dataset, checkpoint=loaded.checkpoint).save(feats)
    params = {"bearing-uav": {"run": str(run), "features": str(feats), "threads": options.threads}}
    report = run_benchmark(
        ds, "test", methods=[*options.baselines, "bearing-uav"], params=params,
        n_routes=options.n_routes, limit=options.test_limit, out_dir=out / "test" / "benchmark",
        log=say, view=_eval_view(loaded.config), routes=None if options.navigation else [],
    )  # fmt: skip
    doc["test"] = {
        "split": "test", "scorings": scorings + 1, "status": "scored",
        "scored_once": scorings == 0, "candidate": chosen, "n_samples": report.n_samples,
        "benchmark": "test/benchmark/benchmark.json", "table": report.to_markdown(),
        "methods": {r.method: r.to_dict() for r in report.rows}, "notes": report.notes,
    }  # fmt: skip
    doc["seconds"] = time.perf_counter() - t0
    _write(out, doc)
    return doc


def _fmt(v: Any, digits: int = 2) -> str:
    return (
        "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}f}"
    )


def protocol_markdown(doc: dict[str, Any]) -> str:
    """The protocol as Markdown: every val number, the rules, the choice, the test table."""
    choice, test = doc["choice"], doc["test"]
    lines = [
        f"# Val-only choice, test once (fingerprint {doc['fingerprint']['fingerprint'][:12]})",
        "",
        f"budget per candidate: {doc['budget']}; config {doc['config']} + "
        f"{doc['common_overrides']}",
        "",
        "| candidate (all numbers on VAL) | options | steps | best step | val loss | "
        "R@1 | MLE (m) | MHE (°) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in doc["candidates"]:
        m = c["val"]["metrics"]
        mark = " **chosen**" if c["name"] == choice["chosen"] else ""
        lines.append(
            f"| {c['name']}{mark} | {' '.join(c['overrides']) or '(config as is)'} | "
            f"{c['training']['steps']} | {c['checkpoint']['step']} | "
            f"{_fmt(c['checkpoint']['val_loss'], 4)} | {_fmt(m.get('recall_at_1'))} | "
            f"{_fmt(m.get('mle_m'))} | {_fmt(m.get('mhe_deg'))} |"
        )
    lines += ["", f"option rule: {choice['option_rule']}", f"checkpoint rule: "
              f"{choice['checkpoint_rule']}", ""]  # fmt: skip
    once = "once" if test.get("scored_once") else f"{test['scorings']} times (--rescore-test)"
    if test.get("status") == "scored":
        lines += [f"TEST ({test['n_samples']} samples), scored {once}, candidate "
                  f"{test['candidate']}:", "", test["table"]]  # fmt: skip
    else:
        lines.append(f"test: {test.get('status')} (scoring {test['scorings']})")
    return "\n".join(lines) + "\n"
