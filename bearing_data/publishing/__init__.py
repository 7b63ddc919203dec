"""Publishing a dataset to the Hugging Face Hub: a staged, Hub-ready folder and its upload.

:func:`stage_hub_folder` writes the folder (``README.md`` dataset card and the data) and
:func:`publish` checks the inputs, refuses a dataset that fails validation (unless ``force``),
stages, and uploads with ``huggingface_hub``; both take one :class:`PublishOptions`.

Modules: ``options`` (the options, checked when made), ``source`` (reading the dataset),
``arrow`` (Arrow columns), ``parquet`` and ``imagefolder`` (the two formats), ``card`` (the
dataset card), ``stage`` (the staged folder and its resume marker), ``hub`` (the upload).
``pyarrow`` and ``huggingface_hub`` are optional (the ``publish`` extra), imported on use.
"""

from __future__ import annotations

from bearing_data.publishing.card import size_category
from bearing_data.publishing.hub import (
    TOKEN_MISSING,
    HubError,
    check_repo_id,
    find_token,
    publish,
    repo_url,
    upload_folder,
)
from bearing_data.publishing.options import (
    DEFAULT_LICENSE,
    DEFAULT_MAX_SHARD_MB,
    FORMATS,
    ROWS_PER_GROUP,
    TILE_MODES,
    PublishOptions,
)
from bearing_data.publishing.source import (
    HUB_SPLITS,
    TILES_CONFIG,
    VIEWS,
    Part,
    validation_summary,
)
from bearing_data.publishing.stage import (
    STAGING_MARKER,
    PublishReport,
    default_out,
    stage_hub_folder,
)

__all__ = [
    "DEFAULT_LICENSE",
    "DEFAULT_MAX_SHARD_MB",
    "FORMATS",
    "HUB_SPLITS",
    "ROWS_PER_GROUP",
    "STAGING_MARKER",
    "TILES_CONFIG",
    "TILE_MODES",
    "TOKEN_MISSING",
    "VIEWS",
    "HubError",
    "Part",
    "PublishOptions",
    "PublishReport",
    "check_repo_id",
    "default_out",
    "find_token",
    "publish",
    "repo_url",
    "size_category",
    "stage_hub_folder",
    "upload_folder",
    "validation_summary",
]
