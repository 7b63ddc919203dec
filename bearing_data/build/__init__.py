"""The dataset builder: a recipe's cities ingested (or synthesised), tiled and sampled.

Modules: ``pipeline`` (``build``, ``tile_into``, ``sample_dataset``: the top-level flow),
``ingest`` (a recipe city read or synthesised), ``tiling`` (tiles, blocks, the city record),
``sampling`` (the poses and patches of a block), ``records`` (the sample JSON and metadata
row), ``rendering`` (the satellite-view warp), ``units`` (the journaled work units and what
a worker keeps open), ``sections`` (manifest sections, invalidation of derived data),
``resume`` (resume keys) and ``reports``.
"""

from __future__ import annotations

from bearing_data.build.ingest import ingest_city
from bearing_data.build.pipeline import (
    build,
    build_recipe_file,
    sample_dataset,
    tile_image,
    tile_into,
)
from bearing_data.build.reports import BuildReport, CityReport
from bearing_data.build.units import BlockJob, BlockTask, run_block_task

__all__ = [
    "BlockJob",
    "BlockTask",
    "BuildReport",
    "CityReport",
    "build",
    "build_recipe_file",
    "ingest_city",
    "run_block_task",
    "sample_dataset",
    "tile_image",
    "tile_into",
]
