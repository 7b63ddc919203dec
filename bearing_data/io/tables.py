"""Dataset tables: ``metadata.csv`` (one row per sample), ``tiles.csv`` and ``blocks.csv``.

Column sets are declared once here and in ``schemas/*.schema.json``; tables for several cities
are merged by replacing the rows of the city being (re)written.
"""

from __future__ import annotations

import io
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bearing_data.errors import DatasetError
from bearing_data.io.codecs import FileRecord
from bearing_data.io.staging import Stage

__all__ = [
    "METADATA_COLUMNS",
    "REFERENCE_COLUMNS",
    "REFERENCE_PYRAMID_COLUMNS",
    "infer_column_kind",
    "merge_city_table",
    "read_table",
    "table_to_csv",
]

#: Columns of bearing-data's own metadata.csv, in order (schemas/metadata.schema.json).
METADATA_COLUMNS: tuple[str, ...] = (
    "sample_id", "city_id", "block_x", "block_y", "sample_index",
    "u", "v", "lon", "lat", "heading_deg", "true_heading_deg", "theta",
    "x_norm", "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina",
    "p1_path", "p2_path", "p3_path", "p4_path", "sat_path", "target_path", "json_path",
    "iou_p1", "iou_p2", "iou_p3", "iou_p4",
    "outside_fraction", "nodata_fraction", "gsd_m", "patch_size",
)  # fmt: skip

#: Columns the reference loader reads, in its order (CONVENTIONS section 5).
REFERENCE_COLUMNS: tuple[str, ...] = (
    "p1_path", "p2_path", "p3_path", "p4_path", "target_path",
    "x_norm", "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina", "theta", "block_x", "block_y",
)  # fmt: skip

#: The reference loader's optional columns, written after :data:`REFERENCE_COLUMNS`
#: (CONVENTIONS section 1; ``sources.reference.pyramid_columns``).
REFERENCE_PYRAMID_COLUMNS: tuple[str, ...] = ("pyr", "alt", "alt_norm", "fov")

_SORT_KEYS = {
    "metadata.csv": ["city_id", "block_y", "block_x", "sample_index"],
    "tiles.csv": ["city_id", "row", "col"],
    "blocks.csv": ["city_id", "block_y", "block_x"],
}


def table_to_csv(df: pd.DataFrame, *, header: bool = True) -> str:
    """CSV text with shortest round-trip float formatting (deterministic, lossless).

    The text is exactly what ``df.to_csv(index=False, lineterminator="\\n")`` writes; tables
    of plain columns (float64, integers, booleans, strings that need no quoting: every table
    the toolkit writes) are formatted column by column, about 2x faster than pandas' row
    writer, and any other table goes to pandas.
    """
    text = _plain_csv(df, header)
    if text is None:
        buf = io.StringIO()
        df.to_csv(buf, index=False, lineterminator="\n", header=header)
        text = buf.getvalue()
    return text


#: Characters that make the CSV writer quote a field (QUOTE_MINIMAL, "\n" line ends).
_QUOTED = (",", '"', "\n", "\r")


def _plain_field_text(values: list[str]) -> bool:
    """True when no field of ``values`` needs quoting."""
    joined = "".join(values)
    return not any(c in joined for c in _QUOTED)


def _column_text(col: pd.Series) -> list[str] | None:
    """A column's fields as pandas' CSV writer formats them, or None when it is not plain."""
    dtype = col.dtype
    if isinstance(dtype, np.dtype):
        if dtype == np.float64:
            numbers = col.to_numpy()
            # float.__repr__ and numpy's str() are both the shortest round-trip digits
            text = list(map(float.__repr__, numbers.tolist()))
            for i in np.flatnonzero(np.isnan(numbers)).tolist():
                text[i] = ""
            return text
        if dtype.kind in "iub":
            return list(map(str, col.tolist()))
        if dtype.kind != "O":
            return None
    elif not isinstance(dtype, pd.StringDtype):
        return None
    values: list[Any] = col.tolist()
    missing = col.isna().to_numpy()
    if missing.any():
        values = ["" if m else v for v, m in zip(values, missing.tolist(), strict=True)]
    if not all(type(v) is str for v in values) or not _plain_field_text(values):
        return None
    return values


#: Rows formatted at a time by :func:`_plain_csv`, which bounds the memory its field strings
#: take (about 20 MB for 33 columns) whatever the table's length.
_CHUNK_ROWS = 8192


def _plain_csv(df: pd.DataFrame, header: bool) -> str | None:
    """:func:`table_to_csv`'s column-wise writer; None for a table it does not cover."""
    names = list(df.columns)
    if len(names) < 2 or not all(type(n) is str for n in names):
        return None  # one field per row gets quoted when empty; leave that to pandas
    if not _plain_field_text(names) or any(n == "" for n in names):
        return None
    parts = [",".join(names) + "\n"] if header else []
    for start in range(0, len(df), _CHUNK_ROWS):
        columns = []
        for _, col in df.iloc[start : start + _CHUNK_ROWS].items():
            text = _column_text(col)
            if text is None:
                return None
            columns.append(text)
        parts.append("\n".join(map(",".join, zip(*columns, strict=True))) + "\n")
    return "".join(parts)


def sort_table(name: str, df: pd.DataFrame) -> pd.DataFrame:
    """A dataset table in its canonical row order (by city, then position)."""
    keys = [k for k in _SORT_KEYS.get(name, ["city_id"]) if k in df.columns]
    return df.sort_values(keys, kind="stable").reset_index(drop=True)


def read_table(path: Path) -> pd.DataFrame:
    """Read one of the dataset's CSV tables, with a clear error when it is missing."""
    if not path.is_file():
        raise DatasetError(
            f"'{path}' is missing", "build the dataset first (bearing-data build / tile / sample)"
        )
    header = pd.read_csv(path, nrows=0).columns
    text = {c: str for c in header if c.endswith(("_id", "_path", "_tile")) or c == "path"}
    return pd.read_csv(path, keep_default_na=False, na_values=[""], dtype=text)


def infer_column_kind(values: Any) -> str:
    """The type of a column not in a schema, from its values as text: ``int64`` when every
    filled value parses as one, else ``float64``, else ``string`` (empty cells ignored)."""
    filled = values[values != ""]
    for kind, dtype in (("int64", np.int64), ("float64", np.float64)):
        try:
            filled.astype(dtype)
        except ValueError:
            continue
        return kind
    return "string"


def merge_city_table(
    stage: Stage, name: str, city_id: str | Collection[str], new_rows: pd.DataFrame
) -> tuple[FileRecord, pd.DataFrame]:
    """Stage ``name`` with the rows of this city (or these cities) replaced by ``new_rows``;
    return the merged table."""
    ids = {city_id} if isinstance(city_id, str) else set(city_id)
    existing = stage.current(name)
    if existing.is_file():
        old = read_table(existing)
        old = old[~old["city_id"].astype(str).isin(ids)]
        merged = pd.concat([old, new_rows], ignore_index=True) if len(old) else new_rows
    else:
        merged = new_rows
    merged = sort_table(name, merged)
    return stage.write_text(name, table_to_csv(merged)), merged
