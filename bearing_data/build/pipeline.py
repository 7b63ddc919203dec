"""The build pipeline: ingest or synthesise each city, tile it, sample it, write the manifest.

``tile_into`` and ``sample_dataset`` are the two steps on their own (the ``tile`` and ``sample``
commands); ``build`` runs both for every city of a recipe into a fresh dataset folder. Every
step is staged (see :mod:`bearing_data.io.staging`): a failure leaves the dataset as it was.
"""

from __future__ import annotations

import re
import shutil
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

from bearing_data import layout
from bearing_data.build.given import POSES_SECTION, plan_poses
from bearing_data.build.ingest import ingest_with_progress
from bearing_data.build.records import metadata_columns
from bearing_data.build.reports import BuildReport, CityReport, completed_report
from bearing_data.build.resume import file_state, job_key, resume
from bearing_data.build.sections import (
    DERIVED_SECTIONS,
    invalidate_derived,
    manifest_sections,
    table_counts,
)
from bearing_data.build.tiling import grid_for, tile_step
from bearing_data.build.units import (
    CityRows,
    CitySampling,
    city_units,
    finish_sampling,
    start_sampling,
)
from bearing_data.dataset import city_ids, dataset_city_size, dataset_recipe
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.estimate import (
    CityPlan,
    Estimate,
    SizeCheck,
    estimate_build,
    estimate_sample,
    preflight,
)
from bearing_data.io.codecs import hash_file
from bearing_data.io.manifest import read_manifest, update_manifest
from bearing_data.io.staging import (
    Stage,
    check_output_root,
    finish_interrupted,
    is_stage,
    staged,
    staged_bytes,
)
from bearing_data.io.tables import merge_city_table, sort_table, table_to_csv
from bearing_data.parallel import Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.recipes import Recipe, load_recipe, parse_recipe
from bearing_data.uav.pose_table import read_pose_file

__all__ = ["build", "build_recipe_file", "sample_dataset", "tile_image", "tile_into"]


def _write_metadata(stage: Stage, columns: list[str], parts: list[bytes]) -> None:
    """Stage metadata.csv as its header and the cities' CSV lines (each city's in table
    order, the cities in id order: the table's order)."""
    header = (",".join(columns) + "\n").encode()  # plain names: what pandas writes
    stage.write_parts(layout.METADATA, [header, *parts])


def _merge_samples(
    stage: Stage, recipe: Recipe, rows: dict[str, CityRows]
) -> tuple[int, tuple[str, ...]]:
    """Stage metadata.csv with the sampled cities' rows in place of theirs; its row count and
    the derived columns it lost. With no other city's row to keep, the cities' lines are
    joined as ``build`` joins them: the bytes the merged table gives, without parsing every
    row back into a table."""
    if not _other_rows(stage.current(layout.METADATA), set(rows)):
        columns = metadata_columns(recipe.uav is not None, recipe.has_query)
        _write_metadata(stage, columns, [rows[k].csv_lines().encode() for k in sorted(rows)])
        return sum(r.n for r in rows.values()), ()
    return _merge_table(stage, rows)


def _merge_table(stage: Stage, rows: dict[str, CityRows]) -> tuple[int, tuple[str, ...]]:
    """:func:`_merge_samples` by the table: the cities' rows parsed into one, merged with the
    staged metadata.csv (other cities' rows kept) and written again."""
    frames = {cid: r.frame() for cid, r in rows.items()}
    meta = merge_city_table(stage, layout.METADATA, list(frames), pd.concat(frames.values()))[1]
    return len(meta), invalidate_derived(stage, meta)


def _other_rows(path: Path, ids: set[str]) -> bool:
    """Whether the table at ``path`` has rows of cities not in ``ids`` (or no city column:
    the table merge then says what is wrong)."""
    if not path.is_file():
        return False
    try:
        table = pd.read_csv(path, usecols=["city_id"], dtype=str, keep_default_na=False)
    except ValueError:
        return True
    return not bool(table["city_id"].isin(ids).all())


def tile_into(recipe: Recipe, root: Path, progress: Progress | None = None) -> BuildReport:
    """Ingest and tile every city of ``recipe`` into the dataset at ``root`` (created if new)."""
    progress = progress or NULL_PROGRESS
    if (root / layout.MANIFEST).is_file():
        old = dataset_recipe(root)
        if (old.grid, old.output) != (recipe.grid, recipe.output):
            raise ParameterError(
                f"dataset '{root}' was tiled with tile size {old.grid.tile_size}, stride "
                f"{old.grid.stride_tiles} and {old.output.image_format} images, not tile size "
                f"{recipe.grid.tile_size}, stride {recipe.grid.stride_tiles} and "
                f"{recipe.output.image_format}",
                "tile new cities with the same settings, or use a new --out",
            )
        recipe = replace(recipe, seed=old.seed, sampling=old.sampling)
    t0 = time.perf_counter()
    report = BuildReport(root)
    with staged(root) as stage:
        for spec in recipe.cities:
            city, source = ingest_with_progress(spec, recipe, progress)
            creport, tiles_df, blocks_df = tile_step(stage, city, source, recipe, progress)
            merge_city_table(stage, layout.TILES_TABLE, city.city_id, tiles_df)
            merge_city_table(stage, layout.BLOCKS_TABLE, city.city_id, blocks_df)
            report.cities.append(creport)
        update_manifest(stage, manifest_sections(recipe, report.cities, stage))
    report.seconds = time.perf_counter() - t0
    return report


def tile_image(
    image: Path,
    root: Path,
    *,
    city_id: str = "01bc",
    tile_size: int = 256,
    stride_tiles: int = 1,
    fit: str = "error",
    black_border: bool = False,
    dsm: Path | None = None,
    image_format: str = "jpg",
    gsd: float | None = None,
    progress: Progress | None = None,
) -> BuildReport:
    """Tile one city image (GeoTIFF, or JPEG/PNG with a sidecar) into the dataset at ``root``:
    :func:`tile_into` with a one-city recipe made of these settings (the ``tile`` command);
    ``gsd`` puts it onto a UTM grid of that many metres per pixel first."""
    if not re.fullmatch(r"[A-Za-z0-9]{2,4}", city_id):
        raise ParameterError(
            f"--city-id '{city_id}' is not 2-4 letters or digits",
            "the reference layout needs ids like 34bc",
        )
    city_entry: dict[str, object] = {"id": city_id, "image": str(image.resolve())}
    if dsm is not None:
        city_entry["dsm"] = str(dsm.resolve())
    if gsd is not None:
        city_entry["gsd"] = gsd
    recipe = parse_recipe(
        {
            "name": root.resolve().name or "dataset",
            "cities": [city_entry],
            "grid": {"tile_size": tile_size, "stride_tiles": stride_tiles},
            "fit": {"fit": fit},
            "nodata": {"black_border": black_border},
            "output": {"image_format": image_format},
        },
        Path.cwd(),
        source="command-line options",
    )
    return tile_into(recipe, root, progress=progress)


def sample_dataset(
    root: Path,
    *,
    per_block: int | None = None,
    seed: int | None = None,
    patch_size: int | None = None,
    cities: list[str] | None = None,
    poses: Path | None = None,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
    size_check: SizeCheck | None = None,
) -> BuildReport:
    """Draw poses and write satellite-view samples for the tiled cities of a dataset.

    ``poses``: a poses file (:mod:`bearing_data.uav.pose_table`); one sample per pose exactly
    there instead of drawn ones, the cities it reaches re-sampled, every pose reported in
    ``poses/report.csv`` (:mod:`bearing_data.build.given`). Blocks are work units run by
    ``scheduler`` (default: in this process); an interrupted run resumes where it stopped
    when called again with the same arguments. A run whose estimate
    exceeds the free disk or memory is refused first (see :mod:`bearing_data.estimate`).
    """
    if poses is not None and per_block is not None:
        raise ParameterError(
            "--per-block and --poses do not go together", "give one pose per row in --poses"
        )
    if per_block is not None and per_block <= 0:
        raise ParameterError(f"--per-block is {per_block}", "give a whole number of at least 1")
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "run 'bearing-data tile CITY --out DATASET' first",
        )
    progress = progress or NULL_PROGRESS
    recipe = dataset_recipe(root)
    sampling = replace(
        recipe.sampling,
        per_block=recipe.sampling.per_block if per_block is None else per_block,
        patch_size=recipe.sampling.patch_size if patch_size is None else patch_size,
    )
    if sampling.patch_size > 2 * recipe.grid.tile_size or sampling.patch_size < 16:
        raise ParameterError(
            f"--patch-size {sampling.patch_size} must be between 16 and a block "
            f"({2 * recipe.grid.tile_size} px)"
        )
    recipe = replace(recipe, sampling=sampling, seed=recipe.seed if seed is None else seed)
    ids = city_ids(root)
    if not ids:
        raise DatasetError(
            f"dataset '{root}' has no tiled city",
            "run 'bearing-data tile CITY --out DATASET' first",
        )
    chosen = cities or ids
    for cid in chosen:
        if cid not in ids:
            raise ParameterError(f"dataset has no city '{cid}'", f"choose from {', '.join(ids)}")
    plan = None
    if poses is not None:
        plan = plan_poses(root, read_pose_file(poses), recipe, sorted(chosen))
        chosen = sorted(plan.blocks)
    t0 = time.perf_counter()
    given = {} if plan is None else {"poses": plan.file.sha256}
    key = job_key("sample", recipe=recipe.to_dict(), cities=chosen,
                   manifest=hash_file(root / layout.MANIFEST), **given)  # fmt: skip
    estimate = _sample_estimate(root, recipe, chosen, scheduler)
    if preflight(estimate, root, size_check, staged=staged_bytes(root, key)):
        return BuildReport(root, estimate=estimate)
    if finish_interrupted(root, key):
        return completed_report(root, time.perf_counter() - t0)
    report = BuildReport(root)
    with staged(root, resume_key=key) as stage, executor(scheduler) as ex:
        ex.warm_up(__name__)
        _, done = resume(stage)
        report.resumed_units = len(done)
        started = []
        for cid in chosen:
            width, height = dataset_city_size(root, cid)
            grid = grid_for(width, height, recipe.grid)
            creport = CityReport(cid, width, height)
            at = None if plan is None else plan.blocks[cid]
            started.append(
                start_sampling(stage, ex, done, root, cid, grid, creport, recipe, poses=at)
            )
        rows: dict[str, CityRows] = {}
        for s in started:
            creport, rows[s.city_id] = finish_sampling(stage, s, recipe, progress)
            report.cities.append(creport)
        n, report.invalidated = _merge_samples(stage, recipe, rows)
        counts = table_counts(stage, {layout.METADATA: n})
        sections = manifest_sections(recipe, report.cities, stage, counts)
        drop = set(DERIVED_SECTIONS) if report.invalidated else set()
        if plan is not None:
            stage.replace_dir(layout.POSES_DIR)
            stage.write_text(layout.POSE_REPORT, table_to_csv(plan.report))
            sections[POSES_SECTION] = plan.manifest_section(root)
            report.poses = plan.counts
        elif set(read_manifest(root).get(POSES_SECTION, {}).get("cities", [])) & set(chosen):
            stage.replace_dir(layout.POSES_DIR)  # drawn samples replace the given ones
            drop.add(POSES_SECTION)
        update_manifest(stage, sections, drop=frozenset(drop))
    report.seconds = time.perf_counter() - t0
    return report


def build(
    recipe: Recipe,
    root: Path,
    *,
    overwrite: bool = False,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
    size_check: SizeCheck | None = None,
) -> BuildReport:
    """Build a whole dataset from a recipe into ``root``, which must be new or empty.

    Each city (ingest + tiles) and each block (samples) is a work unit run on ``scheduler``
    (default: in this process), a city's blocks as soon as its own unit has ended; every
    finished unit is journaled, so the same call after an interruption (Ctrl-C, a kill,
    power loss) redoes only the rest and ends with the same bytes as an uninterrupted build.
    Before anything is written, a build whose estimate exceeds the free disk or memory is
    refused (``size_check``).
    """
    progress = progress or NULL_PROGRESS
    if root.exists() and not root.is_dir():
        raise OutputPathError(f"output path '{root}' is a file, not a folder", "choose a folder")
    t0 = time.perf_counter()
    inputs = [[file_state(c.image), file_state(c.dsm), *map(file_state, (c.images or ())[1:])]
              + [file_state(q) for q in (c.query.images if c.query else ())]
              for c in recipe.cities]  # fmt: skip
    key = job_key("build", recipe=recipe.to_dict(), inputs=inputs, overwrite=overwrite)
    check_output_root(root)  # a place that cannot be written says so before the estimate
    estimate = estimate_build(recipe, scheduler)
    done_bytes = staged_bytes(root, key) if root.is_dir() else 0
    if preflight(estimate, root, size_check, staged=done_bytes):
        return BuildReport(root, estimate=estimate)
    if finish_interrupted(root, key):
        return completed_report(root, time.perf_counter() - t0)
    content = [p for p in root.iterdir() if not is_stage(p)] if root.is_dir() else []
    if content:
        if not overwrite:
            raise OutputPathError(
                f"output folder '{root}' is not empty",
                "choose a new folder or pass --overwrite to replace its contents",
            )
        if not (root / layout.MANIFEST).is_file():
            raise OutputPathError(
                f"refusing to overwrite '{root}': it is not a bearing-data dataset",
                "choose a new folder",
            )
    report = BuildReport(root)
    with staged(root, resume_key=key) as stage, executor(scheduler) as ex:
        ex.warm_up(__name__)
        _, done = resume(stage)
        report.resumed_units = len(done)
        for old in content:
            if old.is_dir():
                stage.replace_dir(old.name)
        # City units run on the workers; the block units of a city are submitted as soon as
        # its city unit ends, before the next city unit is handed over. A build writes its
        # tables afresh, each once.
        tables: dict[str, dict[str, pd.DataFrame]] = {layout.TILES_TABLE: {},
                                                       layout.BLOCKS_TABLE: {}}  # fmt: skip
        # Cities are collected in recipe order, each as soon as all its block units have
        # ended, and let go: their rows as CSV text, not held as the units' records.
        sampling: dict[str, CitySampling] = {}
        samples: dict[str, tuple[int, bytes]] = {}
        order = [spec.id for spec in recipe.cities]

        def collect(wait: bool) -> None:
            while order and order[0] in sampling and (wait or sampling[order[0]].pending.ready()):
                _collect(stage, sampling.pop(order.pop(0)), recipe, progress, report, samples)

        for creport, tiles_df, blocks_df in city_units(stage, ex, done, recipe, progress):
            cid = creport.city_id
            tables[layout.TILES_TABLE][cid] = tiles_df
            tables[layout.BLOCKS_TABLE][cid] = blocks_df
            grid = grid_for(creport.width, creport.height, recipe.grid)
            sampling[cid] = start_sampling(
                stage, ex, done, stage.path, cid, grid, creport, recipe, tiles_df
            )
            collect(wait=False)
        counts: dict[str, int] = {}
        for name, frames in tables.items():  # every city is tiled: written while blocks run
            table = sort_table(name, pd.concat([frames[k] for k in sorted(frames)]))
            stage.write_text(name, table_to_csv(table))
            counts[name.removesuffix(".csv")] = len(table)
        collect(wait=True)
        ex.close(wait=False)  # every unit has ended: the workers go while the manifest is made
        columns = metadata_columns(recipe.uav is not None, recipe.has_query)
        _write_metadata(stage, columns, [samples[k][1] for k in sorted(samples)])
        counts[layout.METADATA.removesuffix(".csv")] = sum(n for n, _ in samples.values())
        update_manifest(stage, manifest_sections(recipe, report.cities, stage, counts))
    if overwrite:
        _remove_unlisted(root)
    report.seconds = time.perf_counter() - t0
    return report


def build_recipe_file(
    recipe: Path,
    root: Path,
    *,
    city_images: dict[str, Path] | None = None,
    gsd: float | None = None,
    overwrite: bool = False,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
    size_check: SizeCheck | None = None,
) -> BuildReport:
    """:func:`build` from a recipe file (the ``build`` command); ``city_images`` gives real
    images for some of its cities, by id; ``gsd`` overrides every image city's (a pyramid
    level)."""
    r = load_recipe(recipe)
    if city_images:
        r = r.with_city_images(city_images)
    if gsd is not None:
        r = r.with_gsd(gsd)
    return build(
        r, root, overwrite=overwrite, progress=progress, scheduler=scheduler, size_check=size_check
    )


def _sample_estimate(
    root: Path, recipe: Recipe, chosen: list[str], scheduler: Scheduler | None
) -> Estimate:
    """The estimate of sampling ``chosen`` cities of a dataset (sizes from their headers,
    other cities' row counts from the manifest)."""
    g = recipe.grid
    plans = [
        CityPlan(cid, *dataset_city_size(root, cid), g.tile_size, g.stride_tiles) for cid in chosen
    ]
    manifest = read_manifest(root)
    others = sum(int(c.get("samples", 0)) for cid, c in manifest.get("cities", {}).items()
                 if cid not in chosen)  # fmt: skip
    size = (root / layout.MANIFEST).stat().st_size
    return estimate_sample(recipe, plans, others, size, scheduler)


def _collect(
    stage: Stage,
    sampling: CitySampling,
    recipe: Recipe,
    progress: Progress,
    report: BuildReport,
    samples: dict[str, tuple[int, bytes]],
) -> None:
    """Finish one city of a build: its metadata rows as CSV lines (row count, UTF-8 text) into
    ``samples``, its completed report into ``report``."""
    creport, rows = finish_sampling(stage, sampling, recipe, progress)
    samples[creport.city_id] = (rows.n, rows.csv_lines().encode())
    report.cities.append(creport)


def _remove_unlisted(root: Path) -> None:
    """After an overwrite, delete top-level files the new manifest does not list."""
    listed = {p.split("/", 1)[0] for p in read_manifest(root).get("files", {})}
    listed.add(layout.MANIFEST)
    for p in root.iterdir():
        if p.name not in listed and not is_stage(p):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
