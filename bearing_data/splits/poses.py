"""The columns of ``metadata.csv`` a split reads, typed, and their footprints."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from bearing_data.errors import DatasetError
from bearing_data.geometry import Footprints

__all__ = ["POSE_COLUMNS", "TILE_COLUMNS", "check_columns", "footprints", "pose_table"]

TILE_COLUMNS = ("p1_path", "p2_path", "p3_path", "p4_path")
POSE_COLUMNS = ("city_id", "block_x", "block_y", "u", "v", "heading_deg", "patch_size")


def check_columns(table: pd.DataFrame, columns: Sequence[str]) -> None:
    """Refuse a metadata table that lacks any of ``columns``."""
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise DatasetError(
            f"metadata has no column(s) {', '.join(missing)}", "rebuild it with bearing-data build"
        )


def pose_table(raw: pd.DataFrame) -> pd.DataFrame:
    """The columns the splitter reads, typed, from ``metadata.csv`` read as text."""
    check_columns(raw, (*POSE_COLUMNS, *TILE_COLUMNS))
    try:
        return pd.DataFrame(
            {
                "city_id": raw["city_id"],
                "block_x": raw["block_x"].astype(np.int64),
                "block_y": raw["block_y"].astype(np.int64),
                "u": raw["u"].astype(np.float64),
                "v": raw["v"].astype(np.float64),
                "heading_deg": raw["heading_deg"].astype(np.float64),
                "patch_size": raw["patch_size"].astype(np.float64),
                **{c: raw[c] for c in TILE_COLUMNS},
            }
        )
    except ValueError as exc:
        raise DatasetError(
            f"metadata.csv has a malformed pose value ({exc})",
            "rebuild the dataset or run bearing-data validate",
        ) from None


def footprints(table: pd.DataFrame) -> Footprints:
    """The patch footprints of a pose table, cities numbered in sorted order."""
    check_columns(table, POSE_COLUMNS)
    city = pd.factorize(table["city_id"].astype(str), sort=True)[0]
    return Footprints.from_arrays(
        table["u"].to_numpy(np.float64),
        table["v"].to_numpy(np.float64),
        table["heading_deg"].to_numpy(np.float64),
        table["patch_size"].to_numpy(np.float64),
        city.astype(np.int64),
    )
