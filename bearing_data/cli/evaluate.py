"""``evaluate``, ``baseline``, ``routes``, ``navigate`` and ``benchmark``: the evaluator's commands.

Thin layers over :mod:`bearing_data.evaluation`; the library is imported inside each command so
that ``bearing-data --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal, cast

import typer

from bearing_data.cli._common import DatasetArg, check_output_path, console, progress_bar

if TYPE_CHECKING:
    from bearing_data.evaluation import EvalDataset, ViewRenderer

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
        help="Query view: 'sat' (satellite-view patch) or 'uav' (the rendered UAV view; samples "
        "without one are skipped).",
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


def _heading_mode(text: str) -> Literal["reference", "estimated"]:
    from bearing_data.errors import ParameterError

    if text not in ("reference", "estimated"):
        raise ParameterError(f"--heading '{text}' is unknown", "use reference or estimated")
    return cast(Literal["reference", "estimated"], text)


def _renderer(ds: EvalDataset, view: str, uav_tilt: float | None) -> ViewRenderer:
    """The navigation renderer of ``--view`` (``--uav-tilt`` only with uav)."""
    from bearing_data.errors import ParameterError
    from bearing_data.evaluation import make_renderer

    if uav_tilt is not None and view != "uav":
        raise ParameterError("--uav-tilt needs --view uav")
    return make_renderer(ds, view, tilt_deg=uav_tilt) if view == "uav" else make_renderer(ds)


def evaluate_cmd(
    dataset: DatasetArg,
    predictions: Annotated[Path, typer.Argument(help="Predictions file (.csv or .parquet).")],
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
) -> None:
    """Score predictions with Recall@1, LSR/HSR@5..30, MLE/MedLE, MHE/MedHE, overall and per city.

    Distances are geodesic through each city's georeference. Writes evaluation.json
    (schemas/evaluation.schema.json), evaluation.md and the per-sample errors.csv.
    """
    from bearing_data.evaluation import EvalDataset, evaluate, read_predictions
    from bearing_data.evaluation._io import csv_text, json_text
    from bearing_data.io.staging import staged

    if plots is not None:
        check_output_path(plots, "--plots", folder=True)
    ds = EvalDataset(dataset)
    preds = read_predictions(predictions)
    report = evaluate(
        ds, preds, split, method=method, source=str(predictions), partial=partial, view=view
    )
    with staged(out) as stage:
        stage.write_text("evaluation.json", json_text(report.to_dict()))
        stage.write_text("evaluation.md", report.to_markdown())
        stage.write_text("errors.csv", csv_text(report.errors))
    typer.echo(report.to_markdown(), nl=False)
    for note in report.notes:
        console.print(f"note: {note}")
    if plots is not None:
        from bearing_data.evaluation.plots import write_evaluation_plots

        with staged(plots) as stage:
            paths = write_evaluation_plots(report, ds, stage.path)
        console.print(f"wrote {len(paths)} figures to {plots}")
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

    With --view uav the queries are the rendered UAV views (uav_path) of the split's samples.
    """
    from bearing_data.evaluation import (
        EvalDataset,
        make_localizer,
        parse_params,
        predict_rows,
        subsample,
        write_predictions,
    )

    check_output_path(out, "--out")
    ds = EvalDataset(dataset)
    localizer = make_localizer(name, **parse_params(param))
    queries, skipped = ds.queries(split, view)
    if skipped:
        console.print(
            f"view uav: {skipped} of {len(queries) + skipped} samples of split '{split}' have "
            "no UAV view; skipped"
        )
    rows = subsample(queries, limit)
    with progress_bar() as progress:
        progress.start(name, len(rows))
        preds, stats = predict_rows(localizer, ds, rows, progress.advance, view=view)
    write_predictions(preds, out)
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
    out: Annotated[Path, typer.Option("--out", "-o", help="GeoJSON to write.")] = Path(
        "routes.geojson"
    ),
    min_length: Annotated[float, typer.Option(help="Shortest route, metres.")] = 500.0,
    max_length: Annotated[float, typer.Option(help="Longest route, metres.")] = 1200.0,
    min_waypoints: Annotated[int, typer.Option(help="Fewest waypoints.")] = 10,
    max_waypoints: Annotated[int, typer.Option(help="Most waypoints.")] = 13,
) -> None:
    """Generate seeded navigation routes inside the map's navigable area (GeoJSON).

    Waypoints lie in the blocks' sampling areas; on small maps long routes wind.
    """
    from bearing_data.evaluation import EvalDataset, generate_routes, write_routes

    check_output_path(out, "--out")
    ds = EvalDataset(dataset)
    cities = [city] if city else ds.city_ids
    routes = []
    for cid in cities:
        routes.extend(
            generate_routes(
                ds, cid, n, seed=seed, min_length=min_length, max_length=max_length,
                min_waypoints=min_waypoints, max_waypoints=max_waypoints,
            )
        )  # fmt: skip
    write_routes(routes, out)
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

    The view at the real pose is the satellite-view crop (--view sat) or the UAV view rendered
    with the dataset's recipe 'uav' settings (--view uav).
    """
    from bearing_data.errors import ParameterError
    from bearing_data.evaluation import (
        EvalDataset,
        NavigationConfig,
        make_localizer,
        navigate,
        parse_params,
        read_routes,
    )
    from bearing_data.evaluation._io import csv_text, json_text
    from bearing_data.io.staging import staged

    if coords not in ("auto", "lnglat", "xy"):
        raise ParameterError(f"--coords '{coords}' is unknown", "use auto, lnglat or xy")
    if plots is not None:
        check_output_path(plots, "--plots", folder=True)
    ds = EvalDataset(dataset)
    coord_mode = cast(Literal["auto", "lnglat", "xy"], coords)
    route_list = read_routes(routes, ds, city, coords=coord_mode)
    config = NavigationConfig(
        step_m=step,
        threshold_m=threshold,
        step_limit_factor=step_limit,
        heading_mode=_heading_mode(heading),
        heading_drift_deg=drift,
    )
    loc = make_localizer(localizer, **parse_params(param))
    renderer = _renderer(ds, view, uav_tilt)
    report = navigate(ds, loc, route_list, config, renderer=renderer)
    report.notes.append(f"view: {view}")
    for r in route_list:
        report.notes.extend(f"{r.route_id}: {n}" for n in r.notes)
    with staged(out) as stage:
        stage.write_text("navigation.json", json_text(report.to_dict()))
        stage.write_text("navigation.md", report.to_markdown())
        stage.write_text("steps.csv", csv_text(report.steps_frame()))
    typer.echo(report.to_markdown(), nl=False)
    if plots is not None:
        from bearing_data.evaluation.plots import write_navigation_plots

        with staged(plots) as stage:
            paths = write_navigation_plots(report, ds, stage.path)
        console.print(f"wrote {len(paths)} trajectory figures to {plots}")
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
    n_routes: Annotated[int, typer.Option(help="Generated routes per city.")] = 2,
    route_seed: Annotated[int, typer.Option(help="Seed of the generated routes.")] = 0,
    limit: Annotated[
        int | None, typer.Option(help="Score every method on the same N evenly spaced samples.")
    ] = None,
    heading: HeadingOption = "reference",
    view: ViewOption = "sat",
    uav_tilt: TiltOption = None,
) -> None:
    """Run every baseline on a split and on the same routes; print the paper-style table.

    With --view uav both the localization queries and the navigation views are UAV views.
    """
    from bearing_data.errors import ParameterError
    from bearing_data.evaluation import (
        BASELINES,
        EvalDataset,
        NavigationConfig,
        read_routes,
        run_benchmark,
    )

    if routes is None and n_routes < 1:
        raise ParameterError(f"--n-routes is {n_routes}", "ask for at least one route")
    if out is not None:
        check_output_path(out, "--out", folder=True)
    ds = EvalDataset(dataset)
    route_list = read_routes(routes, ds) if routes is not None else None
    report = run_benchmark(
        ds,
        split,
        methods=method or BASELINES,
        routes=route_list,
        n_routes=n_routes,
        route_seed=route_seed,
        limit=limit,
        nav_config=NavigationConfig(heading_mode=_heading_mode(heading)),
        out_dir=out,
        log=lambda s: console.print(s),
        view=view,
        renderer=_renderer(ds, view, uav_tilt),
    )
    typer.echo(report.to_markdown(), nl=False)
    for note in report.notes:
        console.print(f"note: {note}")
    console.print(
        f"{report.n_samples} samples ({split}), {len(report.routes)} routes, "
        f"{report.seconds:.1f} s" + (f"; wrote {out}" if out else "")
    )
