"""``train``, ``predict``, ``features`` and ``model-info``: the reference model's commands.

torch is imported inside each command (``bearing-data --help`` works without it); without the
``model`` extra they fail with a one-line error naming it. This module also registers the
evaluator localizer ``bearing-uav`` (see :func:`bearing_uav_localizer`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from bearing_data.cli._common import DatasetArg, check_output_path, console, progress_bar
from bearing_data.evaluation.localizer import register_localizer

if TYPE_CHECKING:
    from bearing_data.evaluation.localizer import Localizer

__all__ = [
    "bearing_uav_localizer",
    "features_cmd",
    "model_info_cmd",
    "predict_cmd",
    "train_cmd",
]

RunArg = Annotated[Path, typer.Argument(help="Run folder (made by 'bearing-data train').")]
DeviceOption = Annotated[
    str | None, typer.Option(help="cpu, cuda or cuda:N (default: the config's, cpu).")
]
CheckpointOption = Annotated[str, typer.Option(help="Which checkpoint: best or last.")]


def _model() -> Any:
    """The model package, or a one-line error naming the extra when torch is missing."""
    import bearing_data.model as model

    return model


def bearing_uav_localizer(**params: Any) -> Localizer:
    """Factory of the ``bearing-uav`` localizer: ``run=RUN`` (required), ``features=FILE``,
    ``checkpoint=best|last``, ``device=cpu``, ``threads=N``, ``batch_size=N``."""
    from bearing_data.errors import ParameterError

    if "run" not in params:
        raise ParameterError(
            "the bearing-uav localizer needs its run folder", "pass --param run=RUN"
        )
    loc: Localizer = _model().ModelLocalizer(**params)
    return loc


register_localizer("bearing-uav", bearing_uav_localizer)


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
    path_root: Annotated[
        Path | None, typer.Option(help="Reference-layout CSV: folder its relative paths start.")
    ] = None,
) -> None:
    """Train Bearing-UAV on DATASET's train split, validating on val; best checkpoint by val loss.

    DATASET is a bearing-data dataset with a split column ('bearing-data split'), or a
    reference-layout metadata.csv. Writes RUN/config.yaml, last.pt, best.pt, metrics.csv,
    metrics.json and loss.png.
    """
    m = _model()
    cfg = m.load_config(config)
    overrides = list(set_)
    if backbone_weights is not None:
        overrides.append(f"model.backbone_weights={json.dumps(str(backbone_weights))}")
    if device is not None:
        overrides.append(f"train.device={device}")
    if max_minutes is not None:
        overrides.append(f"train.max_minutes={max_minutes}")
    cfg = m.apply_overrides(cfg, overrides)
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("train"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not console.is_terminal,
    )
    with bar:
        task = bar.add_task("train", total=None, info="")

        def on_step(s: dict[str, Any]) -> None:
            best = "" if not math.isfinite(s["best"]) else f" best {s['best']:.4f}"
            bar.update(
                task,
                completed=s["step"],
                total=s["total"],
                info=f"ep {s['epoch']} loss {s['loss']:.4f} lr {s['lr']:.1e}{best}",
            )

        result = m.train(
            dataset,
            cfg,
            out,
            resume=resume,
            overwrite=overwrite,
            progress=on_step,
            log=lambda s: console.print(s),
            path_root=path_root,
        )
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
    threads: Annotated[int, typer.Option(help="CPU threads.")] = 2,
    path_root: Annotated[
        Path | None, typer.Option(help="Reference-layout CSV: folder its relative paths start.")
    ] = None,
) -> None:
    """Predict a split with a trained run; write the evaluator's predictions file.

    Score it with 'bearing-data evaluate DATASET PRED --split SPLIT'.
    """
    m = _model()
    from bearing_data.evaluation.predictions import write_predictions

    check_output_path(out, "--out")
    loaded = m.load_run(run, checkpoint, device or "cpu", threads)
    cfg = loaded.config
    sample_table = m.SampleTable.from_source(
        dataset, split, view=view or cfg.data.view, table=table, path_root=path_root
    )
    feats = tile_ids = None
    if features is not None:
        feats = m.FeatureTable.load(features)
        tile_ids = m.dataset_tile_ids(dataset, sample_table)
    with progress_bar() as progress:
        progress.start("predict", len(sample_table))
        df, seconds = m.predict_table(
            loaded, sample_table, batch_size=batch_size, features=feats, tile_ids=tile_ids,
            progress=progress.advance,
        )  # fmt: skip
    write_predictions(df, out)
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
    threads: Annotated[int, typer.Option(help="CPU threads.")] = 2,
) -> None:
    """Precompute every tile's GLUF vector (tiles.csv) into a feature table file.

    The 'bearing-uav' localizer reads it (--param features=FILE), so each navigation step
    encodes only the UAV view.
    """
    m = _model()
    target = out or (run if run.is_dir() else run.parent) / "features.npz"
    check_output_path(target, "--out")
    loaded = m.load_run(run, checkpoint, device or "cpu", threads)
    with progress_bar() as progress:
        from bearing_data.io.tables import read_table

        n = len(read_table(dataset / "tiles.csv"))
        progress.start("features", n)
        table = m.compute_features(
            loaded.model, dataset, checkpoint=loaded.checkpoint, batch_size=batch_size,
            device=loaded.device, progress=progress.advance,
        )  # fmt: skip
    table.save(target)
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
    threads: Annotated[int, typer.Option(help="CPU threads.")] = 2,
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
    from bearing_data.errors import ParameterError

    m = _model()
    if (config is None) == (run is None):
        raise ParameterError("give exactly one of --config and --run")
    if set_ and config is None:
        raise ParameterError("--set needs --config")
    if json_out is not None:
        check_output_path(json_out, "--json")
    if run is not None:
        loaded = m.load_run(run, "best", device, threads)
        model_cfg, net = loaded.config.model, loaded.model
    else:
        model_cfg, net = m.apply_overrides(m.load_config(config), list(set_)).model, None
    info = m.model_info(
        model_cfg, image_size=image_size, repeat=repeat, threads=threads, device=device, model=net
    )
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
    if json_out is not None:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(info.to_dict(), indent=2) + "\n", encoding="utf-8")
