"""Arrow arrays and schemas of the published columns (``pyarrow``, imported only here, on use).

Images are ``{bytes, path}`` structs (the Hub's Image feature); the schema carries the
``huggingface`` features metadata, so ``datasets`` reads the columns with their types.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import DatasetError, MissingDependencyError
from bearing_data.publishing.source import Column

__all__ = [
    "arrow_schema",
    "arrow_values",
    "binary_array",
    "image_array",
    "import_pyarrow",
    "writer_options",
]

#: Columns whose values are all different: a dictionary would only add bytes.
_UNIQUE_COLUMNS = frozenset({"sample_id", "tile_id", "sample_json"})


def import_pyarrow() -> tuple[ModuleType, ModuleType]:
    """``pyarrow`` and ``pyarrow.parquet``, or a MissingDependencyError naming the extra."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise MissingDependencyError("pyarrow", "publish") from None
    return pa, pq


def _arrow_type(pa: ModuleType, kind: str) -> Any:
    if kind == "image":
        return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    return {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64()}.get(
        kind, pa.bool_()
    )


def _hf_feature(kind: str) -> dict[str, str]:
    if kind == "image":
        return {"_type": "Image"}
    return {"dtype": kind, "_type": "Value"}


def arrow_schema(pa: ModuleType, columns: Sequence[Column]) -> Any:
    """The Arrow schema of ``columns``, with the Hub's features in its metadata."""
    features = {c.name: _hf_feature(c.kind) for c in columns}
    meta = {"huggingface": json.dumps({"info": {"features": features}}, separators=(",", ":"))}
    return pa.schema([(c.name, _arrow_type(pa, c.kind)) for c in columns], metadata=meta)


def arrow_values(pa: ModuleType, col: str, values: NDArray[np.str_], kind: str) -> Any:
    """Text cells of one column as an Arrow array of ``kind`` (empty cells: null, or "").

    Numbers are parsed by Arrow's cast (correctly rounded: a float's shortest repr in the CSV
    gives back the same float).
    """
    if kind == "string":
        return pa.array(values, type=pa.string())
    blank = values == ""
    if kind == "bool":
        return pa.array(np.isin(np.char.lower(values), ["true", "1"]), mask=blank)
    import pyarrow.compute as pc

    text = pa.array(values, type=pa.string(), mask=blank if blank.any() else None)
    try:
        return pc.cast(text, pa.int64() if kind == "int64" else pa.float64())
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise DatasetError(
            f"column '{col}' has a value that is not "
            + ("an integer" if kind == "int64" else "a number"),
            "run bearing-data validate to find it",
        ) from None


def binary_array(pa: ModuleType, chunks: Sequence[bytes], type_: Any) -> Any:
    """One Arrow binary (or UTF-8 string) array from byte strings, copied once."""
    lengths = np.fromiter((len(c) for c in chunks), dtype=np.int64, count=len(chunks))
    if lengths.sum() >= 2**31:
        return pa.array(list(chunks), type=type_)
    offsets = np.zeros(len(chunks) + 1, dtype=np.int32)
    offsets[1:] = np.cumsum(lengths)
    data = pa.py_buffer(b"".join(chunks))
    array = pa.Array.from_buffers(type_, len(chunks), [None, pa.py_buffer(offsets), data])
    if type_ == pa.string():
        try:
            array.validate(full=True)
        except pa.ArrowInvalid:
            raise DatasetError(
                "a per-sample JSON file is not valid UTF-8", "run bearing-data validate"
            ) from None
    return array


def image_array(pa: ModuleType, data: Sequence[bytes], paths: Sequence[str]) -> Any:
    """An Image column: the files' bytes and their dataset paths."""
    return pa.StructArray.from_arrays(
        [binary_array(pa, data, pa.binary()), pa.array(list(paths), type=pa.string())],
        names=["bytes", "path"],
    )


def writer_options(pa: ModuleType, columns: Sequence[Column]) -> dict[str, Any]:
    """``ParquetWriter`` options: fixed, so the same rows give the same bytes."""
    plain = [c.name for c in columns if c.kind != "image"]
    options: dict[str, Any] = {
        "compression": "snappy",
        "use_dictionary": [  # repeated values only; ids and JSON documents are unique
            c.name for c in columns if c.kind == "string" and c.name not in _UNIQUE_COLUMNS
        ],
        "write_statistics": plain,
        "write_page_index": True,
    }
    if int(pa.__version__.split(".")[0]) >= 21:
        options["use_content_defined_chunking"] = True  # Xet deduplicates re-uploads
    return options
