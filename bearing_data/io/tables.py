"""Dataset tables: ``metadata.csv`` (one row per sample), ``tiles.csv`` and ``blocks.csv``.

Column sets are declared once here and in ``schemas/*.schema.json``; tables for several cities
are merged by replacing the rows of the city being (re)written.
"""

from __future__ import annotations

import io
import math
from collections.abc import Collection, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pandas as pd
from numpy.typing import NDArray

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
    "rows_csv",
    "rows_from_csv",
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


#: Values whose shortest round-trip digits are tricky (ties, subnormals, the ends of the
#: fixed-point range): orjson must write each as ``float.__repr__`` does, or is not used.
_FLOAT_PROBES = (0.0, -0.0, 0.1, 1.0, 2.5, 1e-4, 0.00012345678901234567, 123456789012345.67,
                 9999999999999998.0, 5e-324, 2.2250738585072014e-308, 0.3, 2 / 3, 1e15, 1e-3,
                 4.35, 0.000123, 1.7976931348623157e308, 9007199254740993.0)  # fmt: skip


@cache
def _orjson_floats_match() -> bool:
    """Whether this orjson writes floats of the fixed-point range as ``float.__repr__``."""
    probes = [x for x in _FLOAT_PROBES if 1e-4 <= abs(x) < 1e16 or x == 0]
    return orjson.dumps(probes).decode()[1:-1].split(",") == list(map(float.__repr__, probes))


def _float_fields(numbers: NDArray[np.float64]) -> list[str]:
    """``float.__repr__`` of every value (the shortest round-trip digits, as pandas' CSV
    writer formats a float64 column), empty for NaN.

    orjson writes the same digits about 4x faster (a 90k-row metadata.csv has 1.8 million
    floats); only where ``repr`` switches to an exponent (below 1e-4, from 1e16) or the value
    is not finite do the two differ, and those few are formatted by ``repr`` itself.
    """
    values = numbers.tolist()
    if not values:
        return []
    if not _orjson_floats_match():
        text = list(map(float.__repr__, values))
    else:
        text = orjson.dumps(values).decode().removeprefix("[").removesuffix("]").split(",")
    with np.errstate(invalid="ignore"):
        magnitude = np.abs(numbers)
        plain = ((magnitude >= 1e-4) & (magnitude < 1e16)) | (numbers == 0)
    for i in np.flatnonzero(~plain).tolist():
        x = values[i]
        text[i] = "" if math.isnan(x) else float.__repr__(x)
    return text


def _column_text(col: pd.Series) -> list[str] | None:
    """A column's fields as pandas' CSV writer formats them, or None when it is not plain."""
    dtype = col.dtype
    if isinstance(dtype, np.dtype):
        if dtype == np.float64:
            return _float_fields(col.to_numpy())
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


#: Column kinds of :func:`rows_csv`: every value an ``int``, a ``float`` or a ``str``.
_KINDS = {int: "i", float: "f", str: "s"}


def rows_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> tuple[str, str] | None:
    """The CSV lines (no header) that :func:`table_to_csv` writes for a table of ``rows`` after
    they went through a work unit's journal, and their column kinds ("i", "f" or "s" per
    column); None when a column mixes types, a row lacks a column or a field needs quoting.

    Lines of several units' rows of the same kinds, joined, are the lines of the table of all
    of them: a column of one Python type takes one dtype in pandas whatever the rows, and each
    field is formatted alone. Where the journal (JSON) writes a non-finite float as null and
    the table reads it back as missing, the field is empty here too.
    """
    if not rows:
        return None
    fields, kinds = [], []
    for name in columns:
        try:
            values = [r[name] for r in rows]
        except KeyError:
            return None
        types = set(map(type, values))
        kind = _KINDS.get(types.pop()) if len(types) == 1 else None
        if kind == "s":
            if not _plain_field_text(values):
                return None
            fields.append(values)
        elif kind == "i":
            fields.append(list(map(str, values)))
        elif kind == "f":
            numbers = np.array(values, dtype=np.float64)
            text = _float_fields(numbers)
            for i in np.flatnonzero(~np.isfinite(numbers)).tolist():
                text[i] = ""
            fields.append(text)
        else:
            return None
        kinds.append(kind)
    return "\n".join(map(",".join, zip(*fields, strict=True))) + "\n", "".join(kinds)


def rows_from_csv(text: str, columns: Sequence[str], kinds: str) -> list[dict[str, Any]]:
    """The rows :func:`rows_csv` wrote (``None`` for an empty float field, as the journal gives
    a non-finite float back): for a table that :func:`rows_csv` cannot join alone."""

    def value(kind: str, field: str) -> int | float | str | None:
        if kind == "f":
            return float(field) if field else None
        return int(field) if kind == "i" else field

    return [
        {name: value(k, f) for name, k, f in zip(columns, kinds, line.split(","), strict=True)}
        for line in text.split("\n")[:-1]
    ]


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
