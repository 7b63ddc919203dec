"""bearing-data: build, curate, validate and publish UAV-to-satellite cross-view datasets.

The Python API (each name also lives in its own module, shown in :data:`API`)::

    from pathlib import Path
    import bearing_data as bd

    recipe = bd.load_recipe("recipes/demo.yaml")
    bd.build_dataset(recipe, Path("demo-dataset"))
    bd.split_dataset(Path("demo-dataset"), strategy="region")
    test = bd.select_split(bd.read_table(Path("demo-dataset/metadata.csv")), "test")

Names are imported on first use, so ``import bearing_data`` stays light (no torch, no
rasterio until a function needs it) and the package never imports its own modules eagerly.
The core builder needs only numpy, OpenCV, rasterio and pyproj; the reference model lives
behind the optional ``[model]`` extra (:mod:`bearing_data.model`).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> the module that defines it (``module:name`` where the name differs there;
#: ``build`` is ``build_dataset`` here, as ``bearing_data.build`` is the build package).
API: dict[str, str] = {
    # recipes and builds
    "Recipe": "bearing_data.recipes",
    "load_recipe": "bearing_data.recipes",
    "parse_recipe": "bearing_data.recipes",
    "build_dataset": "bearing_data.build.pipeline:build",
    "tile_into": "bearing_data.build.pipeline",
    "sample_dataset": "bearing_data.build.pipeline",
    "BuildReport": "bearing_data.build.reports",
    "Scheduler": "bearing_data.scheduler",
    # inputs
    "Georeference": "bearing_data.sources.georef",
    "load_city": "bearing_data.sources.city",
    "write_synthetic_city": "bearing_data.sources.synth.io",
    # reading a built dataset
    "city_ids": "bearing_data.dataset",
    "dataset_recipe": "bearing_data.dataset",
    "load_dataset_city": "bearing_data.dataset",
    "read_city_record": "bearing_data.dataset",
    "read_sample_json": "bearing_data.dataset",
    "select_split": "bearing_data.dataset",
    "read_table": "bearing_data.io.tables",
    # steps on a built dataset
    "render_dataset": "bearing_data.uav.dataset",
    "attach_uav": "bearing_data.uav.attach",
    "export_poses": "bearing_data.uav.poses",
    "split_dataset": "bearing_data.splits.dataset",
    "augment_dataset": "bearing_data.augment.dataset",
    "check_dataset": "bearing_data.validation.check",
    "score_dataset": "bearing_data.curation",
    "curate_dataset": "bearing_data.curation",
    "export_reference": "bearing_data.export",
    "PublishOptions": "bearing_data.publishing.options",
    "stage_hub_folder": "bearing_data.publishing.stage",
    "publish": "bearing_data.publishing.hub",
    "write_croissant": "bearing_data.metadata.croissant",
    "write_stac": "bearing_data.metadata.stac",
    # evaluation
    "EvalDataset": "bearing_data.evaluation.dataset",
    "evaluate": "bearing_data.evaluation.metrics",
    "run_benchmark": "bearing_data.evaluation.benchmark",
    # errors
    "BearingDataError": "bearing_data.errors",
}

__all__ = ["API", "__version__", *sorted(API)]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use (PEP 562)."""
    target = API.get(name)
    if target is None:
        raise AttributeError(f"module 'bearing_data' has no attribute '{name}'")
    module, _, attr = target.partition(":")
    value = getattr(importlib.import_module(module), attr or name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *API})
