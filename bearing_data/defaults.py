"""Defaults that a library module and the command line share, in a module that imports
nothing: the CLI's option defaults come from here, so starting ``bearing-data`` does not
import the libraries behind every command (each command imports its own when it runs, and
``build`` starts its workers before that; see :func:`bearing_data.parallel.early_start`)."""

from __future__ import annotations

__all__ = ["DEFAULT_LICENSE", "DEFAULT_MAX_SHARD_MB", "DUP_DISTANCE_PX", "DUP_HEADING_DEG"]

#: Near-duplicate samples (curation): centres at most this far apart, in pixels...
DUP_DISTANCE_PX = 16.0
#: ...and headings at most this far apart, in degrees.
DUP_HEADING_DEG = 10.0
#: ``publish``: no permission implied; the imagery's own licence decides what others may do.
DEFAULT_LICENSE = "other"
#: ``publish``: the largest Parquet shard, in MB.
DEFAULT_MAX_SHARD_MB = 500.0
