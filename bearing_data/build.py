"""The build pipeline: ingest or synthesise each city, tile it, sample it, write the manifest.

``tile_into`` and ``sample_dataset`` are the two steps on their own (the ``tile`` and ``sample``
commands); ``build`` runs both for every city of a recipe into a fresh dataset folder. Every
step is staged (see :mod:`bearing_data.output`): a failure leaves the dataset as it was.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.city import CityImage, load_city
from bearing_data.errors import DatasetError, OutputPathError, ParameterError
from bearing_data.manifest import SEED_DERIVATION, read_manifest, update_manifest
from bearing_data.metadata import METADATA_COLUMNS, merge_city_table, read_table, table_to_csv
from bearing_data.output import Stage, hash_file, staged
from bearing_data.recipes import CitySpec, Recipe, parse_recipe
from bearing_data.sampling import SampleContext, render_block
from bearing_data.synth.io import synthetic_city
from bearing_data.tiling import load_dataset_city, make_grid, tile_city, write_city

__all__ = ["BuildReport", "CityReport", "build", "ingest_city", "sample_dataset", "tile_into"]


@dataclass
class CityReport:
    """What one city contributed."""

    city_id: str
    width: int
    height: int
    tiles: int = 0
    blocks: int = 0
    samples: int = 0
    redraws: int = 0
    dropped: int = 0
    uav: int = 0
    uav_dsm: bool = False


@dataclass
class BuildReport:
    """Counts and timing of a build or step."""

    root: Path
    cities: list[CityReport] = field(default_factory=list)
    seconds: float = 0.0
    invalidated: tuple[str, ...] = ()

    @property
    def samples(self) -> int:
        return sum(c.samples for c in self.cities)

    @property
    def tiles(self) -> int:
        return sum(c.tiles for c in self.cities)

    @property
    def blocks(self) -> int:
        return sum(c.blocks for c in self.cities)


class Progress:
    """Progress callbacks the CLI connects to a rich progress bar (no-ops by default)."""

    def start(self, description: str, total: int) -> None:
        """A new task of ``total`` units begins."""

    def advance(self, n: int = 1) -> None:
        """``n`` more units are done."""


def ingest_city(spec: CitySpec, recipe: Recipe) -> tuple[CityImage, dict[str, Any]]:
    """Load (or generate) one city of a recipe; return it with its provenance record."""
    if spec.synthetic is not None:
        s = spec.synthetic
        city = synthetic_city(spec.id, seed=s.seed, size=s.size, gsd=s.gsd, center=s.center)
        return city, {"kind": "synthetic", "seed": s.seed, "size": s.size, "gsd": s.gsd,
                      "center_lonlat": list(s.center)}  # fmt: skip
    if spec.image is None:  # the recipe schema rules this out; kept for direct API callers
        raise ParameterError(f"city '{spec.id}' has neither image nor synthetic source")
    city = load_city(
        spec.image,
        spec.id,
        tile_size=recipe.grid.tile_size,
        fit=recipe.fit,
        nodata=recipe.nodata,
        dsm_path=spec.dsm,
    )
    return city, {"kind": "file", "path": str(spec.image), "sha256": hash_file(spec.image)}


def _ingest_with_progress(
    spec: CitySpec, recipe: Recipe, progress: Progress
) -> tuple[CityImage, dict[str, Any]]:
    verb = "synthesising" if spec.synthetic is not None else "reading"
    progress.start(f"{verb} {spec.id}", 1)
    city, source = ingest_city(spec, recipe)
    progress.advance(1)
    return city, source


def _tile_city(
    stage: Stage, city: CityImage, source: dict[str, Any], recipe: Recipe, progress: Progress
) -> CityReport:
    grid = make_grid(city, recipe.grid)
    write_city(stage, city, grid, source=source)
    progress.start(f"tiling {city.city_id}", grid.n_tile_rows * grid.n_tile_cols)
    tiles_df, blocks_df = tile_city(stage, city, grid, recipe.output, progress.advance)
    merge_city_table(stage, layout.TILES_TABLE, city.city_id, tiles_df)
    merge_city_table(stage, layout.BLOCKS_TABLE, city.city_id, blocks_df)
    return CityReport(city.city_id, city.width, city.height, len(tiles_df), len(blocks_df))


def _sample_city(stage: Stage, city: CityImage, recipe: Recipe, progress: Progress) -> CityReport:
    grid = make_grid(city, recipe.grid)
    staged_tiles = stage.path / layout.TILES_TABLE
    tiles = read_table(staged_tiles if staged_tiles.is_file() else stage.root / layout.TILES_TABLE)
    tiles = tiles[tiles["city_id"].astype(str) == city.city_id]
    ctx = SampleContext(
        city=city,
        grid=grid,
        sampling=recipe.sampling,
        output=recipe.output,
        nodata=recipe.nodata,
        camera=recipe.camera,
        seed=recipe.seed,
        tile_paths=dict(zip(tiles["tile_id"], tiles["path"], strict=True)),
    )
    stage.replace_dir(f"sat/{city.city_id}")
    stage.replace_dir(f"uav/{city.city_id}")  # UAV views of the old samples are stale
    uav = None if recipe.uav is None else _uav_renderer(city, recipe)
    blocks = grid.blocks()
    report = CityReport(city.city_id, city.width, city.height, blocks=len(blocks))
    rows: list[dict[str, Any]] = []
    progress.start(f"sampling {city.city_id}", len(blocks) * recipe.sampling.per_block)
    for block in blocks:
        result = render_block(ctx, block)
        if uav is not None:
            report.uav += uav.extend_block(result)
            report.uav_dsm = city.dsm is not None
        stage.write_many(result.files)
        rows.extend(result.rows)
        report.redraws += result.redraws
        report.dropped += result.dropped
        progress.advance(recipe.sampling.per_block)
    report.samples = len(rows)
    df = pd.DataFrame(rows, columns=list(METADATA_COLUMNS) + ["uav_path"] * (uav is not None))
    merge_city_table(stage, layout.METADATA, city.city_id, df)
    return report


#: Columns, folders and manifest sections computed from the samples by later commands
#: (split, augment, score, curate): new samples make them stale, so re-sampling removes them.
DERIVED_COLUMNS = (
    "split",
    "weather",
    "weather_params",
    "weather_path",
    "texture",
    "dup_group",
    "flag",
)
DERIVED_DIRS = ("splits", "weather")
DERIVED_SECTIONS = ("split", "augment", "curation", "scores")


def _invalidate_derived(stage: Stage) -> tuple[str, ...]:
    """Drop what split/augment/score/curate derived from the old samples; return the columns."""
    staged_meta = stage.path / layout.METADATA
    meta = read_table(staged_meta)
    stale = tuple(c for c in DERIVED_COLUMNS if c in meta.columns)
    if stale:
        stage.write_text(layout.METADATA, table_to_csv(meta.drop(columns=list(stale))))
        for folder in DERIVED_DIRS:
            stage.replace_dir(folder)
    return stale


def _uav_renderer(city: CityImage, recipe: Recipe) -> Any:
    """The UAV view renderer of a city (recipes with a ``uav`` section)."""
    from bearing_data.uav.dataset import UavRenderer

    assert recipe.uav is not None
    return UavRenderer(
        city,
        recipe.uav,
        recipe.sampling.patch_size,
        recipe.seed,
        recipe.output.image_format,
        recipe.output.jpeg_quality,
        layout.city_dsm(city.city_id) if city.dsm is not None else None,
    )


def _manifest_sections(recipe: Recipe, reports: list[CityReport], stage: Stage) -> dict[str, Any]:
    counts: dict[str, Any] = {}
    for name in (layout.TILES_TABLE, layout.BLOCKS_TABLE, layout.METADATA):
        p = stage.path / name if (stage.path / name).is_file() else stage.root / name
        if p.is_file():
            counts[name.removesuffix(".csv")] = len(read_table(p))
    resolved = recipe.to_dict()
    previous = read_manifest(stage.root).get("recipe", {}).get("cities", [])
    new_ids = {c["id"] for c in resolved["cities"]}
    resolved["cities"] = [c for c in previous if c["id"] not in new_ids] + resolved["cities"]
    uav: dict[str, Any] = {}
    if recipe.uav is not None and any(r.samples for r in reports):
        from bearing_data.uav.dataset import manifest_section, spec_record

        resolved["uav"] = spec_record(recipe.uav)
        uav["uav"] = manifest_section(recipe.uav, {
            r.city_id: {"rendered": r.uav, "captured": 0, "dsm": r.uav_dsm} for r in reports
        })  # fmt: skip
    return {
        **uav,
        "recipe": resolved,
        "seeds": {"root_seed": recipe.seed, "block_seed": SEED_DERIVATION},
        "counts": counts,
        "cities": {
            r.city_id: {
                "width": r.width,
                "height": r.height,
                **({"tiles": r.tiles, "blocks": r.blocks} if r.tiles else {}),
                **(
                    {"samples": r.samples, "redraws": r.redraws, "dropped": r.dropped}
                    if r.samples or r.dropped
                    else {}
                ),
            }
            for r in reports
        },
    }


def tile_into(recipe: Recipe, root: Path, progress: Progress | None = None) -> BuildReport:
    """Ingest and tile every city of ``recipe`` into the dataset at ``root`` (created if new)."""
    progress = progress or Progress()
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
            city, source = _ingest_with_progress(spec, recipe, progress)
            report.cities.append(_tile_city(stage, city, source, recipe, progress))
        update_manifest(stage, _manifest_sections(recipe, report.cities, stage))
    report.seconds = time.perf_counter() - t0
    return report


def dataset_recipe(root: Path) -> Recipe:
    """The recipe a dataset was tiled with (from its manifest)."""
    manifest = read_manifest(root)
    if "recipe" not in manifest:
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json with a recipe)",
            "run 'bearing-data tile' or 'bearing-data build' to create one",
        )
    data = dict(manifest["recipe"])
    for city in data.get("cities", []):
        city.pop("dsm", None)
    return parse_recipe(data, root, source=f"manifest of '{root}'")


def sample_dataset(
    root: Path,
    *,
    per_block: int | None = None,
    seed: int | None = None,
    patch_size: int | None = None,
    cities: list[str] | None = None,
    progress: Progress | None = None,
) -> BuildReport:
    """Draw poses and write satellite-view samples for the tiled cities of a dataset."""
    if per_block is not None and per_block <= 0:
        raise ParameterError(f"--per-block is {per_block}", "give a whole number of at least 1")
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "run 'bearing-data tile CITY --out DATASET' first",
        )
    progress = progress or Progress()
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
    ids = sorted(p.parent.name for p in (root / "cities").glob("*/city.json"))
    chosen = cities or ids
    for cid in chosen:
        if cid not in ids:
            raise ParameterError(f"dataset has no city '{cid}'", f"choose from {', '.join(ids)}")
    t0 = time.perf_counter()
    report = BuildReport(root)
    with staged(root) as stage:
        for cid in chosen:
            city, _ = load_dataset_city(root, cid)
            report.cities.append(_sample_city(stage, city, recipe, progress))
        report.invalidated = _invalidate_derived(stage)
        update_manifest(
            stage,
            _manifest_sections(recipe, report.cities, stage),
            drop=frozenset(DERIVED_SECTIONS) if report.invalidated else frozenset(),
        )
    report.seconds = time.perf_counter() - t0
    return report


def build(
    recipe: Recipe, root: Path, *, overwrite: bool = False, progress: Progress | None = None
) -> BuildReport:
    """Build a whole dataset from a recipe into ``root``, which must be new or empty."""
    progress = progress or Progress()
    if root.exists() and not root.is_dir():
        raise OutputPathError(f"output path '{root}' is a file, not a folder", "choose a folder")
    if root.is_dir() and any(root.iterdir()):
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
    t0 = time.perf_counter()
    report = BuildReport(root)
    with staged(root) as stage:
        for old in sorted(root.iterdir()):
            if old.is_dir() and old != stage.path:
                stage.replace_dir(old.name)
        for spec in recipe.cities:
            city, source = _ingest_with_progress(spec, recipe, progress)
            creport = _tile_city(stage, city, source, recipe, progress)
            sreport = _sample_city(stage, city, recipe, progress)
            creport.samples, creport.redraws = sreport.samples, sreport.redraws
            creport.dropped = sreport.dropped
            creport.uav, creport.uav_dsm = sreport.uav, sreport.uav_dsm
            report.cities.append(creport)
            del city
        update_manifest(stage, _manifest_sections(recipe, report.cities, stage))
    if overwrite:
        _remove_unlisted(root)
    report.seconds = time.perf_counter() - t0
    return report


def _remove_unlisted(root: Path) -> None:
    """After an overwrite, delete top-level files the new manifest does not list."""
    listed = {p.split("/", 1)[0] for p in read_manifest(root).get("files", {})}
    listed.add(layout.MANIFEST)
    for p in root.iterdir():
        if p.name not in listed:
            shutil.rmtree(p) if p.is_dir() else p.unlink()
