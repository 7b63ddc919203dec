"""``evaluate``, ``baseline``, ``routes``, ``navigate`` and ``benchmark``: the evaluator's commands.

Each parses its options, calls one function of :mod:`bearing_data.evaluation.commands` and
prints; the library is imported inside each command so that ``bearing-data --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import DatasetArg, console, progress_bar

__all__ = ["baseline_cmd", "benchmark_cmd", "evaluate_cmd", "navigate_cmd", "routes_cmd"]

SplitOption = Annotated[
    str,
    typer.Option(help="Split to use: train, val, test, excluded, or all (every sample)."),
]
ParamOption = Annotated[
    list[str],
    typer.Option("--param", help="Localizer parameter KEY=VALUE (repeatable), e.g. sigma_m=5."),
]
PlotsOption = Annotated[Path | None, typer.Option(help="Also write PNG figures into this folder.")]
ViewOption = Annotated[
    str,
    typer.Option(
        "--view",
        help="Query view: 'sat' (satellite-view patch), 'uav' (the rendered UAV view) or "
        "'query' (the patch of the city's second epoch, recipe key query:); samples without "
        "one are skipped.",
    ),
]
TiltOption = Annotated[
    float | None,
    typer.Option(
        "--uav-tilt",
        help="With --view uav, navigation views at this fixed tilt (degrees) instead of one "
        "drawn per step from the recipe's uav.tilt_deg range (seeded by the pose).",
    ),
]
HeadingOption = Annotated[
    str,
    typer.Option(
        "--heading",
        help="'reference': the UAV turns exactly to the commanded azimuth (reference code); "
        "'estimated': it turns by the azimuth minus its believed heading.",
    ),
]


def evaluate_cmd(
    dataset: DatasetArg,
    predictions: Annotated[
        Path | None, typer.Argument(help="Predictions file (.csv or .parquet).")
    ] = None,
    split: SplitOption = "test",
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for evaluation.json/.md and errors.csv.")
    ] = Path("evaluation"),
    plots: PlotsOption = None,
    method: Annotated[
        str | None, typer.Option(help="Method name in the report (default: file stem).")
    ] = None,
    partial: Annotated[
        bool, typer.Option(help="Score only the split samples that have a prediction.")
    ] = False,
    view: ViewOption = "sat",
    compare: Annotated[
        tuple[Path, Path] | None,
        typer.Option(
            "--compare",
            help="Two predictions files A B (instead of PREDICTIONS): the paired difference "
            "A - B of every metric with its 95% interval, into comparison.json/.md.",
        ),
    ] = None,
) -> None:
    """Score predictions with Recall@1, LSR/HSR@5..30, MLE/MedLE, MHE/MedHE, overall and per city.

    Distances are geodesic through each city's georeference. Writes evaluation.json
    (schemas/evaluation.schema.json), evaluation.md and the per-sample errors.csv; the overall
    metrics get 95% intervals from a bootstrap over blocks (region cells for a region split).
    """
    from bearing_data.errors import ParameterError
    from bearing_data.evaluation.commands import compare_command, evaluate_command

    if (predictions is None) == (compare is None):
        raise ParameterError(
            "evaluate needs one PREDICTIONS file or --compare A B, not both or neither",
            "give a predictions file, or two after --compare",
        )
    if compare is not None:
        result = compare_command(dataset, compare, out, split=split, partial=partial, view=view)
        typer.echo(result.to_markdown(), nl=False)
        for note in result.notes:
            console.print(f"note: {note}")
        console.print(f"wrote {out}/comparison.json, comparison.md")
        return
    assert predictions is not None
    report, figures = evaluate_command(
        dataset, predictions, out, split=split, plots=plots, method=method, partial=partial,
        view=view,
    )  # fmt: skip
    typer.echo(report.to_markdown(), nl=False)
    for note in report.notes:
        console.print(f"note: {note}")
    if plots is not None:
        console.print(f"wrote {len(figures)} figures to {plots}")
    console.print(f"wrote {out}/evaluation.json, evaluation.md, errors.csv")


def baseline_cmd(
    name: Annotated[
        str,
        typer.Argument(
            help="Localizer: m2t-oracle, m2t-retrieval, feature-matching, oracle+noise, "
            "or any registered name / module:factory."
        ),
    ],
    dataset: DatasetArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Predictions file to write.")],
    split: SplitOption = "test",
    limit: Annotated[
        int | None, typer.Option(help="At most this many samples, evenly spaced.")
    ] = None,
    param: ParamOption = [],  # noqa: B006 - typer reads the default, it is never mutated
    view: ViewOption = "sat",
) -> None:
    """Run a baseline (or any registered localizer) on a split and write its predictions.

    With --view uav the queries are the rendered UAV views (uav_path) of the split's samples,
    with --view query their patches of the second epoch (query_path).
    """
    from bearing_data.evaluation.commands import baseline_command

    with progress_bar() as progress:
        result = baseline_command(
            name, dataset, out, split=split, limit=limit, params=param, view=view,
            progress=progress, note=console.print,
        )  # fmt: skip
    stats = result.stats
    fails = "" if stats.failures is None else f", {stats.failures} matching failures"
    console.print(
        f"{name}: {stats.n} predictions in {stats.seconds:.2f} s "
        f"({stats.queries_per_second:.1f} queries/s){fails}; wrote {out}"
    )


def routes_cmd(
    dataset: DatasetArg,
    city: Annotated[str | None, typer.Option(help="City id (default: every city).")] = None,
    n: Annotated[int, typer.Option("--n", help="Routes per city.")] = 2,
    seed: Annotated[int, typer.Option(help="Seed; route i depends on (seed, city, i).")] = 0,
    split: Annotated[
        str | None,
        typer.Option(
            help="Keep every leg (with a 20 m margin) on this split's blocks: for a city "
            "hold-out the test city, for a region split its test cells (default: whole cities)."
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="GeoJSON to write.")] = Path(
        "routes.geojson"
    ),
    min_length: Annotated[float, typer.Option(help="Shortest route, metres.")] = 500.0,
    max_length: Annotated[float, typer.Option(help="Longest route, metres.")] = 1200.0,
    min_waypoints: Annotated[int, typer.Option(help="Fewest waypoints.")] = 10,
    max_waypoints: Annotated[int, typer.Option(help="Most waypoints.")] = 13,
) -> None:
    """Generate seeded navigation routes inside the map's navigable area (GeoJSON).

    Waypoints lie in the blocks' sampling areas; on small maps long routes wind. With --split
    every leg stays on that split's blocks (held-out ground).
    """
    from bearing_data.evaluation.commands import routes_command

    routes = routes_command(
        dataset, out, city=city, n=n, seed=seed, split=split, min_length=min_length,
        max_length=max_length, min_waypoints=min_waypoints, max_waypoints=max_waypoints,
    )  # fmt: skip
    for r in routes:
        console.print(f"  {r.route_id}: {r.n_waypoints} waypoints, {r.length_m:.1f} m")
    console.print(f"wrote {len(routes)} routes to {out}")


def navigate_cmd(
    dataset: DatasetArg,
    localizer: Annotated[str, typer.Option(help="Localizer name (see 'baseline').")],
    routes: Annotated[
        Path, typer.Option(help="Routes: bearing-data GeoJSON or a reference route JSON.")
    ],
    city: Annotated[
        str | None, typer.Option(help="City of a reference route (or a filter).")
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for navigation.json/.md and steps.csv.")
    ] = Path("navigation"),
    plots: PlotsOption = None,
    param: ParamOption = [],  # noqa: B006 - typer reads the default, it is never mutated
    heading: HeadingOption = "reference",
    step: Annotated[float, typer.Option(help="Step length, metres.")] = 25.0,
    threshold: Annotated[float, typer.Option(help="Waypoint radius, metres.")] = 20.0,
    step_limit: Annotated[
        float, typer.Option(help="Step limit as a multiple of route length / step.")
    ] = 3.0,
    drift: Annotated[
        float, typer.Option(help="Yaw drift per step, degrees (Gaussian sigma).")
    ] = 0.0,
    coords: Annotated[
        str, typer.Option(help="Route coordinates to use: auto, lnglat or xy.")
    ] = "auto",
    view: ViewOption = "sat",
    uav_tilt: TiltOption = None,
) -> None:
    """Fly routes with a localizer in the Bearing-Naver loop; report SR@20, SPL and NE.

    The view at the real pose is the satellite-view crop (--view sat), the crop of the city's
    query image (--view query) or the UAV view rendered with the dataset's recipe 'uav'
    settings (--view uav).
    """
    from bearing_data.evaluation.commands import navigate_command

    report, figures = navigate_command(
        dataset, localizer, routes, out, city=city, plots=plots, params=param, heading=heading,
        step=step, threshold=threshold, step_limit=step_limit, drift=drift, coords=coords,
        view=view, uav_tilt=uav_tilt,
    )  # fmt: skip
    typer.echo(report.to_markdown(), nl=False)
    if plots is not None:
        console.print(f"wrote {len(figures)} trajectory figures to {plots}")
    console.print(f"wrote {out}/navigation.json, navigation.md, steps.csv")


def benchmark_cmd(
    dataset: DatasetArg,
    split: SplitOption = "test",
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Folder for every output of the run.")
    ] = None,
    method: Annotated[
        list[str], typer.Option(help="Method to run (repeatable; default: every baseline).")
    ] = [],  # noqa: B006 - typer reads the default, it is never mutated
    routes: Annotated[
        Path | None, typer.Option(help="Routes file (default: --n-routes generated per city).")
    ] = None,
    n_routes: Annotated[
        int | None,
        typer.Option(
            help="Generated routes per city, on the split's ground (default: 20 in all, "
            "shared over the split's cities)."
        ),
    ] = None,
    route_seed: Annotated[int, typer.Option(help="Seed of the generated routes.")] = 0,
    limit: Annotated[
        int | None, typer.Option(help="Score every method on the same N evenly spaced samples.")
    ] = None,
    heading: HeadingOption = "reference",
    view: ViewOption = "sat",
    uav_tilt: TiltOption = None,
) -> None:
    """Run every baseline on a split and on the same routes; print the paper-style table.

    Generated routes lie on the split's ground; every number gets its 95% bootstrap interval.
    With --view uav (query) both the localization queries and the navigation views are UAV
    views (crops of the query image).
    """
    from bearing_data.evaluation.commands import benchmark_command

    report = benchmark_command(
        dataset, split=split, out=out, methods=method, routes=routes, n_routes=n_routes,
        route_seed=route_seed, limit=limit, heading=heading, view=view, uav_tilt=uav_tilt,
        log=console.print,
    )  # fmt: skip
    typer.echo(report.to_markdown(), nl=False)
    for note in report.notes:
        console.print(f"note: {note}")
    console.print(
        f"{report.n_samples} samples ({split}), {len(report.routes)} routes, "
        f"{report.seconds:.1f} s" + (f"; wrote {out}" if out else "")
    )
