"""Ingest: a recipe city read from its image file (with its DSM) or synthesised, with the
provenance record that ``city.json`` keeps of it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from bearing_data.errors import ParameterError
from bearing_data.io.codecs import hash_file
from bearing_data.progress import Progress
from bearing_data.recipes import CitySpec, QuerySpec, Recipe, SyntheticSpec
from bearing_data.sources.city import CityImage, QueryImage, load_city
from bearing_data.sources.warp import load_warped_city, warp_query

__all__ = ["ingest_city", "ingest_query", "ingest_with_progress", "input_record", "synthetic_query"]


def ingest_city(spec: CitySpec, recipe: Recipe) -> tuple[CityImage, dict[str, Any]]:
    """Load (or generate) one city of a recipe; return it with its provenance record."""
    if spec.synthetic is not None:
        from bearing_data.sources.synth.io import synthetic_city  # not loaded for file cities

        s = spec.synthetic
        city = synthetic_city(spec.id, seed=s.seed, size=s.size, gsd=s.gsd, center=s.center)
        if s.query is not None:
            city = replace(city, query=synthetic_query(s))
        return city, {"kind": "synthetic", "seed": s.seed, "size": s.size, "gsd": s.gsd,
                      "center_lonlat": list(s.center)}  # fmt: skip
    if spec.image is None:  # the recipe schema rules this out; kept for direct API callers
        raise ParameterError(f"city '{spec.id}' has neither image nor synthetic source")
    if spec.warp is not None:  # put onto a target grid (sources.warp)
        city = load_warped_city(
            spec.images or (spec.image,),
            spec.id,
            spec.warp,
            tile_size=recipe.grid.tile_size,
            nodata=recipe.nodata,
            dsm_path=spec.dsm,
        )
    else:
        city = load_city(
            spec.image,
            spec.id,
            tile_size=recipe.grid.tile_size,
            fit=recipe.fit,
            nodata=recipe.nodata,
            dsm_path=spec.dsm,
        )
    source: dict[str, Any] = {"kind": "file", **input_record(spec.image, recipe)}
    if spec.dsm is not None:
        source["dsm"] = input_record(spec.dsm, recipe)
    if spec.query is not None:
        city = replace(city, query=ingest_query(city, spec.query, recipe))
    return city, source


def synthetic_query(s: SyntheticSpec) -> QueryImage:
    """A synthetic city's query epoch (:func:`sources.synth.generate_query_epoch`) as the
    city's second epoch: every drawn value recorded, with its change mask and its own DSM."""
    from bearing_data.sources.synth.epoch import generate_query_epoch

    epoch = generate_query_epoch(s.size, s.gsd, s.seed, s.query)
    record = {"kind": "synthetic", "params": epoch.params, "nodata_fraction": 0.0}
    return QueryImage(epoch.rgb, None, record, change_mask=epoch.change_mask, dsm=epoch.dsm)


def ingest_query(city: CityImage, spec: QuerySpec, recipe: Recipe) -> QueryImage:
    """A file city's second epoch on the city's grid (:func:`sources.warp.warp_query`), its
    files recorded like the image's: path as the recipe names it, name, size, sha256."""
    query = warp_query(spec.images, city.georef, spec.warp, city.city_id, recipe.nodata)
    files = query.record.pop("files")
    query.record["sources"] = [
        {"path": recipe.written_path(p), **f} for p, f in zip(spec.images, files, strict=True)
    ]
    return query


def input_record(path: Path, recipe: Recipe) -> dict[str, Any]:
    """What a dataset records of an input file: name, size, sha256 and the path as the recipe
    names it (relative to the recipe), never an absolute path of the building machine."""
    return {
        "path": recipe.written_path(path),
        "name": path.name,
        "size": path.stat().st_size,
        "sha256": hash_file(path),
    }


def ingest_with_progress(
    spec: CitySpec, recipe: Recipe, progress: Progress
) -> tuple[CityImage, dict[str, Any]]:
    """:func:`ingest_city` as one step of ``progress``."""
    verb = "synthesising" if spec.synthetic is not None else "reading"
    progress.start(f"{verb} {spec.id}", 1)
    city, source = ingest_city(spec, recipe)
    progress.advance(1)
    return city, source
