"""What a build or step records in the dataset beside its files: the manifest sections it
writes, and the invalidation of what later commands derived from the samples it replaces.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.build.reports import CityReport
from bearing_data.io.manifest import SEED_DERIVATION, read_manifest
from bearing_data.io.staging import Stage
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.recipes import Recipe
from bearing_data.uav.spec import manifest_section, spec_record

__all__ = [
    "DERIVED_COLUMNS",
    "DERIVED_DIRS",
    "DERIVED_SECTIONS",
    "invalidate_derived",
    "manifest_sections",
    "table_counts",
]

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
DERIVED_DIRS = (layout.SPLITS_DIR, layout.WEATHER_DIR)
DERIVED_SECTIONS = ("split", "augment", "curation", "scores")


def invalidate_derived(stage: Stage, meta: pd.DataFrame) -> tuple[str, ...]:
    """Drop what split/augment/score/curate derived from the old samples (``meta``: the
    staged metadata.csv); return the columns."""
    stale = tuple(c for c in DERIVED_COLUMNS if c in meta.columns)
    if stale:
        stage.write_text(layout.METADATA, table_to_csv(meta.drop(columns=list(stale))))
        for folder in DERIVED_DIRS:
            stage.replace_dir(folder)
    return stale


def table_counts(stage: Stage, known: dict[str, int]) -> dict[str, int]:
    """Row counts of the dataset's tables as the stage leaves them, for the manifest; those
    in ``known`` (by file name) are not read again."""
    counts = {}
    for name in (layout.TILES_TABLE, layout.BLOCKS_TABLE, layout.METADATA):
        if name in known:
            counts[name.removesuffix(".csv")] = known[name]
            continue
        p = stage.current(name)
        if p.is_file():
            counts[name.removesuffix(".csv")] = len(read_table(p))
    return counts


def manifest_sections(
    recipe: Recipe,
    reports: list[CityReport],
    stage: Stage,
    counts: dict[str, int] | None = None,
) -> dict[str, Any]:
    """The manifest sections a build or step writes (``counts``: the tables' row counts, read
    from the tables when not given)."""
    if counts is None:
        counts = table_counts(stage, {})
    resolved = recipe.to_dict()
    previous = read_manifest(stage.root).get("recipe", {}).get("cities", [])
    new_ids = {c["id"] for c in resolved["cities"]}
    resolved["cities"] = [c for c in previous if c["id"] not in new_ids] + resolved["cities"]
    uav: dict[str, Any] = {}
    if recipe.uav is not None and any(r.samples for r in reports):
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
