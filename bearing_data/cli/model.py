"""``train``, ``predict``, ``features`` and ``model-info``: the reference model's commands.

Each parses its options, calls one function of :mod:`bearing_data.model.commands` and prints.
torch is imported inside each command (``bearing-data --help`` works without it); without the
``model`` extra they fail with a one-line error naming it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import typer

from bearing_data.cli._common import (
    DatasetArg,
    console,
    progress_bar,
    step_bar,
)

__all__ = ["features_cmd", "model_info_cmd", "predict_cmd", "train_cmd"]

RunArg = Annotated[Path, typer.Argument(help="Run folder (made by 'bearing-data train').")]
DeviceOption = Annotated[
    str | None, typer.Option(help="cpu, cuda or cuda:N (default: the config's, cpu).")
]
CheckpointOption = Annotated[str, typer.Option(help="Which checkpoint: best or last.")]
PathRootOption = Annotated[
    Path | None, typer.Option(help="Reference-layout CSV: folder its relative paths start.")
]
ThreadsOption = Annotated[int, typer.Option(help="CPU threads.")]


def _commands() -> Any:
    """The model commands' module, or a one-line error naming the extra when torch is missing."""
    import bearing_data.model.commands as commands

    return commands


def train_cmd(
    dataset: DatasetArg,
    config: Annotated[Path, typer.Option(help="Model config YAML (recipes/model-*.yaml).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Run folder to write.")],
    resume: Annotated[bool, typer.Option(help="Continue from RUN/last.pt.")] = False,
    overwrite: Annotated[bool, typer.Option(help="Replace a run already in --out.")] = False,
    set_: Annotated[
        list[str],
        typer.Option("--set", help="Override a config key, SECTION.KEY=VALUE (repeatable)."),
    ] = [],  # noqa: B006 - typer reads the default, it is never mutated
    backbone_weights: Annotated[
        Path | None,
        typer.Option(help="torchvision-format backbone state dict (.pth) on disk."),
    ] = None,
    device: DeviceOption = None,
    max_minutes: Annotated[
        float | None, typer.Option(help="Stop after this many minutes (train.max_minutes).")
    ] = None,
    path_root: PathRootOption = None,
) -> None:
    """Train Bearing-UAV on DATASET's train split, validating on val; best checkpoint by val loss.

    DATASET is a bearing-data dataset with a split column ('bearing-data split'), or a
    reference-layout metadata.csv. Writes RUN/config.yaml, last.pt, best.pt, metrics.csv,
    metrics.json and loss.png.
    """
    commands = _commands()
    with step_bar("train") as update:

        def on_step(s: dict[str, Any]) -> None:
            best = "" if not math.isfinite(s["best"]) else f" best {s['best']:.4f}"
            info = f"ep {s['epoch']} loss {s['loss']:.4f} lr {s['lr']:.1e}{best}"
            update(s["step"], s["total"], info)

        result = commands.train_from_config(
            dataset, config, out, overrides=set_, backbone_weights=backbone_weights,
            device=device, max_minutes=max_minutes, resume=resume, overwrite=overwrite,
            progress=on_step, log=lambda s: console.print(s), path_root=path_root,
        )  # fmt: skip
    console.print(
        f"wrote {out}/best.pt (step {result.best_step}, val loss {result.best_val_loss:.4f}), "
        "last.pt, metrics.csv, metrics.json, loss.png"
    )


def predict_cmd(
    run: RunArg,
    dataset: DatasetArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Predictions file (.csv/.parquet).")],
    split: Annotated[str, typer.Option(help="train, val, test, excluded or all.")] = "test",
    checkpoint: CheckpointOption = "best",
    features: Annotated[
        Path | None, typer.Option(help="Tile feature table from 'bearing-data features'.")
    ] = None,
    view: Annotated[
        str | None, typer.Option(help="Query column: target, sat or uav (default: the run's).")
    ] = None,
    table: Annotated[
        str | None,
        typer.Option(help="Metadata table inside DATASET, e.g. weather/fog/metadata.csv."),
    ] = None,
    batch_size: Annotated[int, typer.Option(help="Queries per forward pass.")] = 64,
    device: DeviceOption = None,
    threads: ThreadsOption = 2,
    path_root: PathRootOption = None,
) -> None:
    """Predict a split with a trained run; write the evaluator's predictions file.

    Score it with 'bearing-data evaluate DATASET PRED --split SPLIT'.
    """
    commands = _commands()
    with progress_bar() as progress:
        result = commands.predict_split(
            run, dataset, out, split=split, checkpoint=checkpoint, features=features, view=view,
            table=table, batch_size=batch_size, device=device, threads=threads,
            path_root=path_root, progress=progress,
        )  # fmt: skip
    df, seconds = result.predictions, result.seconds
    console.print(
        f"{len(df)} predictions ({split}) in {seconds:.1f} s "
        f"({len(df) / max(seconds, 1e-9):.1f} queries/s); wrote {out}"
    )


def features_cmd(
    run: RunArg,
    dataset: DatasetArg,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Table to write (default RUN/features.npz).")
    ] = None,
    checkpoint: CheckpointOption = "best",
    batch_size: Annotated[int, typer.Option(help="Tiles per forward pass.")] = 64,
    device: DeviceOption = None,
    threads: ThreadsOption = 2,
) -> None:
    """Precompute every tile's GLUF vector (tiles.csv) into a feature table file.

    The 'bearing-uav' localizer reads it (--param features=FILE), so each navigation step
    encodes only the UAV view.
    """
    commands = _commands()
    target = commands.features_path(run, out)
    with progress_bar() as progress:
        table = commands.write_features(
            run, dataset, target, checkpoint=checkpoint, batch_size=batch_size, device=device,
            threads=threads, progress=progress,
        )  # fmt: skip
    console.print(
        f"{len(table)} tile vectors of {table.vectors.shape[1]} in "
        f"{table.meta['seconds']:.1f} s; wrote {target}"
    )


def model_info_cmd(
    config: Annotated[
        Path | None, typer.Option(help="Model config YAML (random weights are enough).")
    ] = None,
    run: Annotated[Path | None, typer.Option(help="Or a run folder / checkpoint.")] = None,
    set_: Annotated[
        list[str],
        typer.Option("--set", help="Override a --config key, SECTION.KEY=VALUE (repeatable)."),
    ] = [],  # noqa: B006 - typer reads the default, it is never mutated
    image_size: Annotated[int, typer.Option(help="Input side (px) for GFLOPs and timing.")] = 256,
    repeat: Annotated[int, typer.Option(help="Timed single steps (median reported).")] = 30,
    threads: ThreadsOption = 2,
    device: Annotated[str, typer.Option(help="cpu or cuda.")] = "cpu",
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Also write the figures as JSON.")
    ] = None,
) -> None:
    """Parameters, on-disk size (MB), GFLOPs per sample and single-step inference time.

    GFLOPs are counted by torch's FlopCounterMode (2 per multiply-add); the step is one
    navigation step with the feature table: encode the UAV view, fuse with four tile vectors,
    both heads (batch 1).
    """
    commands = _commands()
    info = commands.measure_model(
        config=config, run=run, overrides=set_, image_size=image_size, repeat=repeat,
        threads=threads, device=device, json_out=json_out,
    )  # fmt: skip
    from rich.table import Table

    t = Table(title=f"{info.backbone} at {image_size}x{image_size}, {info.device}")
    t.add_column("metric")
    t.add_column("value", justify="right")
    t.add_row("parameters", f"{info.params:,} ({info.trainable_params:,} trainable)")
    t.add_row("model size (MB)", f"{info.size_mb:.1f}")
    t.add_row("GFLOPs / navigation step (UVP + fusion)", f"{info.gflops_step:.2f}")
    t.add_row("GFLOPs / full forward (5 images)", f"{info.gflops_forward:.2f}")
    t.add_row(f"step time, ms (median, {threads} threads)", f"{info.step_ms:.1f}")
    t.add_row("step time, ms (p90)", f"{info.step_ms_p90:.1f}")
    console.print(t)
    typer.echo(json.dumps(info.to_dict()))
