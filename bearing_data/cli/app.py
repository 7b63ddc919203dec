"""The root ``bearing-data`` command and its sub-commands, each with an example in --help."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import typer

from bearing_data import __version__
from bearing_data.cli._common import BearingGroup
from bearing_data.cli.augment import augment_cmd
from bearing_data.cli.build import build_cmd, sample_cmd, tile_cmd
from bearing_data.cli.curate import curate_cmd, score_cmd
from bearing_data.cli.evaluate import (
    baseline_cmd,
    benchmark_cmd,
    evaluate_cmd,
    navigate_cmd,
    routes_cmd,
)
from bearing_data.cli.export import export_reference_cmd
from bearing_data.cli.model import features_cmd, model_info_cmd, predict_cmd, train_cmd
from bearing_data.cli.preview import preview_cmd
from bearing_data.cli.publish import publish_cmd
from bearing_data.cli.split import split_cmd
from bearing_data.cli.synth import synth_cmd
from bearing_data.cli.uav import attach_uav_cmd, export_poses_cmd, preview_uav_cmd, render_cmd
from bearing_data.cli.validate import validate_cmd

__all__ = ["app", "main"]

app = typer.Typer(
    cls=BearingGroup,
    name="bearing-data",
    help="Build, curate, validate and publish UAV-to-satellite cross-view datasets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"bearing-data {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Build, curate, validate and publish UAV-to-satellite cross-view datasets."""


_COMMANDS: list[tuple[str, Callable[..., None], str]] = [
    ("build", build_cmd, "bearing-data build recipes/demo.yaml --out demo-dataset"),
    (
        "synth",
        synth_cmd,
        "bearing-data synth city.tif --seed 3 --size 4096 --gsd 0.25 --lon 121.56 --lat 25.03",
    ),
    ("tile", tile_cmd, "bearing-data tile city.tif --out my-dataset --city-id 34bc"),
    ("sample", sample_cmd, "bearing-data sample my-dataset --per-block 100 --seed 42"),
    (
        "export-reference",
        export_reference_cmd,
        "bearing-data export-reference demo-dataset --out demo-reference",
    ),
    ("preview", preview_cmd, "bearing-data preview demo-dataset --block 3,4 --out block.png"),
    (
        "evaluate",
        evaluate_cmd,
        "bearing-data evaluate demo-dataset pred.csv --split test --out eval --plots eval/plots",
    ),
    (
        "baseline",
        baseline_cmd,
        "bearing-data baseline feature-matching demo-dataset --split test --out pred.csv",
    ),
    (
        "routes",
        routes_cmd,
        "bearing-data routes demo-dataset --city d1bc --n 2 --out routes.geojson",
    ),
    (
        "navigate",
        navigate_cmd,
        "bearing-data navigate demo-dataset --localizer oracle+noise --param sigma_m=5 "
        "--routes routes.geojson --out nav --plots nav/plots",
    ),
    ("benchmark", benchmark_cmd, "bearing-data benchmark demo-dataset --split test --out bench"),
    ("augment", augment_cmd, "bearing-data augment demo-dataset --condition rain --split test"),
    ("split", split_cmd, "bearing-data split demo-dataset --strategy region --cell 2"),
    ("validate", validate_cmd, "bearing-data validate demo-dataset --deep --json report.json"),
    ("score", score_cmd, "bearing-data score demo-dataset --dup-distance 16 --dup-heading 10"),
    (
        "curate",
        curate_cmd,
        "bearing-data curate demo-dataset --min-texture 2.5 --max-nodata 0.05 --report blocks.csv",
    ),
    (
        "publish",
        publish_cmd,
        "bearing-data publish demo-dataset --repo-id my-org/bearing-demo --dry-run",
    ),
    (
        "train",
        train_cmd,
        "bearing-data train demo-dataset --config recipes/model-tiny.yaml --out run",
    ),
    (
        "predict",
        predict_cmd,
        "bearing-data predict run demo-dataset --split test --out run/pred_test.csv",
    ),
    ("features", features_cmd, "bearing-data features run demo-dataset --out run/features.npz"),
    ("model-info", model_info_cmd, "bearing-data model-info --config recipes/model-vgg16.yaml"),
    ("render", render_cmd, "bearing-data render demo-dataset --view uav --tilt 0,30"),
    (
        "attach-uav",
        attach_uav_cmd,
        "bearing-data attach-uav demo-dataset --from captures/ --poses poses.csv --tolerance-m 5",
    ),
    (
        "export-poses",
        export_poses_cmd,
        "bearing-data export-poses demo-dataset --format kml --out poses.kml",
    ),
    ("preview-uav", preview_uav_cmd, "bearing-data preview-uav demo-dataset --out uav.png"),
]

for _name, _fn, _example in _COMMANDS:
    app.command(_name, epilog=f"Example:  {_example}")(_fn)


def main() -> None:
    """Console-script entry point."""
    app()
