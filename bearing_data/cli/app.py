"""The root ``bearing-data`` command and its sub-commands, each with an example in --help."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import typer

from bearing_data import __version__
from bearing_data.cli._common import BearingGroup
from bearing_data.cli.augment import augment_cmd
from bearing_data.cli.build import build_cmd, sample_cmd, tile_cmd
from bearing_data.cli.cities import cities_cmd
from bearing_data.cli.curate import curate_cmd, score_cmd
from bearing_data.cli.evaluate import (
    baseline_cmd,
    benchmark_cmd,
    evaluate_cmd,
    navigate_cmd,
    routes_cmd,
)
from bearing_data.cli.export import export_reference_cmd
from bearing_data.cli.metadata import croissant_cmd, stac_cmd
from bearing_data.cli.model import features_cmd, model_info_cmd, predict_cmd, train_cmd
from bearing_data.cli.poses import poses_from_images_cmd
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


#: One example per command, shown under its --help (the second word names the command).
_EXAMPLES = """
bearing-data build recipes/demo.yaml --out demo-dataset
bearing-data synth city.tif --seed 3 --size 4096 --gsd 0.25 --lon 121.56 --lat 25.03
bearing-data tile city.tif --out my-dataset --city-id 34bc
bearing-data cities ortho.vrt --size-m 1024 --gsd 0.25 --out recipe.yaml
bearing-data sample my-dataset --per-block 100 --seed 42
bearing-data export-reference demo-dataset --out demo-reference
bearing-data preview demo-dataset --block 3,4 --out block.png
bearing-data evaluate demo-dataset pred.csv --split test --out eval --plots eval/plots
bearing-data baseline feature-matching demo-dataset --split test --out pred.csv
bearing-data routes demo-dataset --city d1bc --n 2 --out routes.geojson
bearing-data navigate demo-dataset --localizer oracle+noise --param sigma_m=5 \
--routes routes.geojson --out nav --plots nav/plots
bearing-data benchmark demo-dataset --split test --out bench
bearing-data augment demo-dataset --condition rain --split test
bearing-data split demo-dataset --strategy region --cell 2
bearing-data validate demo-dataset --deep --json report.json
bearing-data score demo-dataset --dup-distance 16 --dup-heading 10
bearing-data curate demo-dataset --min-texture 2.5 --max-nodata 0.05 --report blocks.csv
bearing-data publish demo-dataset --repo-id my-org/bearing-demo --dry-run
bearing-data croissant demo-dataset --license cc-by-4.0
bearing-data stac demo-dataset --out demo-stac
bearing-data train demo-dataset --config recipes/model-tiny.yaml --out run
bearing-data predict run demo-dataset --split test --out run/pred_test.csv
bearing-data features run demo-dataset --out run/features.npz
bearing-data model-info --config recipes/model-vgg16.yaml
bearing-data render demo-dataset --view uav --tilt 0,30
bearing-data attach-uav demo-dataset --from captures/ --poses poses.csv --tolerance-m 5
bearing-data export-poses demo-dataset --format kml --out poses.kml
bearing-data poses-from-images flight/ --out poses.csv --declination 0
bearing-data preview-uav demo-dataset --out uav.png
"""

_FUNCTIONS: dict[str, Callable[..., None]] = {
    "build": build_cmd, "synth": synth_cmd, "tile": tile_cmd, "sample": sample_cmd,
    "cities": cities_cmd,
    "export-reference": export_reference_cmd, "preview": preview_cmd, "evaluate": evaluate_cmd,
    "baseline": baseline_cmd, "routes": routes_cmd, "navigate": navigate_cmd,
    "benchmark": benchmark_cmd, "augment": augment_cmd, "split": split_cmd,
    "validate": validate_cmd, "score": score_cmd, "curate": curate_cmd, "publish": publish_cmd,
    "croissant": croissant_cmd, "stac": stac_cmd,
    "train": train_cmd, "predict": predict_cmd, "features": features_cmd,
    "model-info": model_info_cmd, "render": render_cmd, "attach-uav": attach_uav_cmd,
    "export-poses": export_poses_cmd, "preview-uav": preview_uav_cmd,
    "poses-from-images": poses_from_images_cmd,
}  # fmt: skip


def _examples() -> dict[str, str]:
    """Command name -> its example line (a trailing backslash continues a line)."""
    lines = _EXAMPLES.replace("\\\n", "").strip().splitlines()
    return {line.split()[1]: line for line in lines}


#: Every command: name, function, example (in ``--help`` order).
_EXAMPLE_OF = _examples()
_COMMANDS: list[tuple[str, Callable[..., None], str]] = [
    (name, fn, _EXAMPLE_OF[name]) for name, fn in _FUNCTIONS.items()
]
for _name, _fn, _example in _COMMANDS:
    app.command(_name, epilog=f"Example:  {_example}")(_fn)


def main() -> None:
    """Console-script entry point."""
    app()
