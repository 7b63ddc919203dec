"""What a publication is asked for: one frozen :class:`PublishOptions`, checked when made.

Staging (:func:`~bearing_data.publishing.stage.stage_hub_folder`) and publishing
(:func:`~bearing_data.publishing.hub.publish`) both take it, so a Python caller and the CLI
get the same one-line errors for a bad format, tiles mode, licence or shard size.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from bearing_data.defaults import DEFAULT_LICENSE, DEFAULT_MAX_SHARD_MB
from bearing_data.errors import ParameterError
from bearing_data.parallel import Scheduler

__all__ = [
    "DEFAULT_LICENSE",
    "DEFAULT_MAX_SHARD_MB",
    "FORMATS",
    "ROWS_PER_GROUP",
    "TILE_MODES",
    "PublishOptions",
]

FORMATS: tuple[str, ...] = ("parquet", "imagefolder")
TILE_MODES: tuple[str, ...] = ("table", "embed")
ROWS_PER_GROUP = 100
_LICENSE_RE = re.compile(r"^[a-z0-9][a-z0-9.+-]*$")


@dataclass(frozen=True)
class PublishOptions:
    """The Hub repository and how the dataset is staged for it.

    ``fmt`` is ``parquet`` or ``imagefolder``; ``tiles`` (Parquet only) ``table`` (a tiles
    config referenced by id) or ``embed`` (four tile images in every row); ``pretty_name``
    defaults to the recipe name. ``scheduler`` runs the staging work units (default: in this
    process); the staged bytes do not depend on it. The repository id itself is checked by
    :func:`~bearing_data.publishing.hub.publish` (that check needs ``huggingface_hub``).
    """

    repo_id: str
    fmt: str = "parquet"
    tiles: str = "table"
    license: str = DEFAULT_LICENSE
    pretty_name: str | None = None
    max_shard_mb: float = DEFAULT_MAX_SHARD_MB
    rows_per_group: int = ROWS_PER_GROUP
    scheduler: Scheduler | None = None

    def __post_init__(self) -> None:
        if self.fmt not in FORMATS:
            raise ParameterError(
                f"--format '{self.fmt}' is unknown", f"choose {' or '.join(FORMATS)}"
            )
        if self.tiles not in TILE_MODES:
            raise ParameterError(
                f"--tiles '{self.tiles}' is unknown", f"choose {' or '.join(TILE_MODES)}"
            )
        if self.fmt == "imagefolder" and self.tiles != "table":
            raise ParameterError(
                "--tiles applies to --format parquet only",
                "drop --tiles (imagefolder has the tile files as image columns)",
            )
        if not _LICENSE_RE.match(self.license):
            raise ParameterError(
                f"--license '{self.license}' is not a Hub licence identifier",
                "give a lower-case id such as cc-by-4.0, cc-by-nc-4.0, mit or other",
            )
        if not math.isfinite(self.max_shard_mb) or self.max_shard_mb <= 0:
            raise ParameterError(
                f"--max-shard-mb is {self.max_shard_mb}", "give a positive size in MB"
            )
        if self.rows_per_group < 1:
            raise ParameterError(f"rows per group is {self.rows_per_group}", "give at least 1")

    @property
    def max_bytes(self) -> int:
        """The largest Parquet shard, in bytes."""
        return int(self.max_shard_mb * 1_000_000)

    @property
    def tiles_config(self) -> bool:
        """Whether tiles are published once, as their own config (Parquet, ``table``)."""
        return self.fmt == "parquet" and self.tiles == "table"
