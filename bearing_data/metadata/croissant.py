"""Croissant (MLCommons) metadata of a dataset folder, built and checked with ``mlcroissant``.

:func:`write_croissant` writes ``croissant.json`` (default: in the dataset root, where its
relative ``contentUrl`` and ``includes`` resolve): the files with sha256 (tables, manifest,
split files, each city's image, DSM, record and sidecar), one FileSet per image folder, and
record sets ``splits`` (cr:Split), ``cities`` (CRS, transform, WGS84 box), ``samples`` (every
metadata.csv column, typed), one per view (``satellite-view``, ``query-view``, ``uav-view``:
the image and every column) and ``tiles``. The builders here are shared with the Hub
folder's document (:mod:`bearing_data.publishing.croissant`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from bearing_data import __version__, layout
from bearing_data.dataset import dataset_files
from bearing_data.errors import DatasetError
from bearing_data.io.codecs import json_bytes, write_atomic
from bearing_data.io.staging import check_output_path
from bearing_data.metadata.describe import (
    CITATION,
    DatasetInfo,
    column_description,
    column_kinds,
    file_sha256,
    import_optional,
    load_info,
    rai_statements,
)
from bearing_data.progress import NULL_PROGRESS, Progress

__all__ = [
    "CONFORMS_TO",
    "CroissantReport",
    "build_metadata",
    "check_croissant",
    "cities_record_set",
    "cr_field",
    "dataset_croissant",
    "quiet",
    "splits_record_set",
    "write_croissant",
]

CONFORMS_TO = "http://mlcommons.org/croissant/1.1"
#: Croissant's split URLs by split name (the dataset's and the Hub's).
SPLIT_URLS = {
    "train": "cr:TrainingSplit",
    "val": "cr:ValidationSplit",
    "validation": "cr:ValidationSplit",
    "test": "cr:TestSplit",
}
_FORMATS = {
    ".csv": "text/csv",
    ".json": "application/json",
    ".tif": "image/tiff",
    ".jpg": "image/jpeg",
    ".png": "image/png",
    ".parquet": "application/x-parquet",
    ".md": "text/markdown",
}


@dataclass
class CroissantReport:
    """What :func:`write_croissant` wrote."""

    path: Path
    record_sets: list[str]
    files: int  # FileObjects (each with sha256)
    file_sets: int
    notes: list[str] = field(default_factory=list)


@contextmanager
def quiet() -> Iterator[None]:
    """mlcroissant logs its (recommendation) warnings through absl: keep the terminal clean."""
    logger = logging.getLogger("absl")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def encoding_format(rel: str) -> str:
    return _FORMATS.get(PurePosixPath(rel).suffix.lower(), "application/octet-stream")


def _dtype(mlc: Any, kind: str) -> Any:
    return {
        "int64": mlc.DataType.INTEGER,
        "float64": mlc.DataType.FLOAT,
        "bool": mlc.DataType.BOOL,
        "image": mlc.DataType.IMAGE_OBJECT,
    }.get(kind, mlc.DataType.TEXT)


def cr_field(
    mlc: Any, rs: str, name: str, kind: str, source: Any, desc: str = "", refs: str | None = None
) -> Any:
    """A Croissant field ``rs/name`` of ``kind`` (int64, float64, bool, string, image)."""
    return mlc.Field(
        id=f"{rs}/{name}",
        name=name,
        description=desc or None,
        data_types=[_dtype(mlc, kind)],
        source=source,
        references=mlc.Source(field=refs) if refs else None,
    )


def file_object(mlc: Any, root: Path, rel: str, size: int | None = None) -> Any:
    """A FileObject of a file under ``root`` (path checked, sha256 computed)."""
    path = dataset_files(root, [rel], table=layout.MANIFEST)[0]
    return mlc.FileObject(
        id=rel,
        name=rel,
        content_url=rel,
        content_size=f"{size if size is not None else path.stat().st_size} B",
        encoding_formats=[encoding_format(rel)],
        sha256=file_sha256(root, rel),
    )


def splits_record_set(mlc: Any, names: Sequence[str]) -> Any:
    """The ``splits`` enumeration (cr:Split) that a ``split`` field references."""
    return mlc.RecordSet(
        id="splits",
        name="splits",
        description="The splits of the samples (bearing-data split).",
        key="splits/name",
        data_types=[mlc.DataType.SPLIT],
        fields=[
            mlc.Field(id="splits/name", name="name", data_types=[mlc.DataType.TEXT]),
            mlc.Field(id="splits/url", name="url", data_types=[mlc.DataType.URL]),
        ],
        data=[{"splits/name": s, "splits/url": SPLIT_URLS[s]} for s in names if s in SPLIT_URLS],
    )


def cities_record_set(mlc: Any, info: DatasetInfo) -> Any:
    """One record per city: CRS, affine transform, size, GSD and WGS84 bounding box."""
    kinds = {
        "city_id": "string",
        "crs": "string",
        "transform": "string",
        "width": "int64",
        "height": "int64",
        "gsd_m": "float64",
        "west": "float64",
        "south": "float64",
        "east": "float64",
        "north": "float64",
    }
    rows = []
    for c in info.cities:
        west, south, east, north = c.bbox()
        values = {
            "city_id": c.city_id,
            "crs": c.crs_name,
            "transform": " ".join(repr(v) for v in c.transform),
            "width": c.georef.width,
            "height": c.georef.height,
            "gsd_m": float(c.record.get("gsd_m", 0.0)),
            "west": west,
            "south": south,
            "east": east,
            "north": north,
        }
        rows.append({f"cities/{k}": v for k, v in values.items()})
    return mlc.RecordSet(
        id="cities",
        name="cities",
        description="Each city image: CRS, affine transform (rasterio order a b c d e f, pixel "
        "to CRS), size in pixels, ground sampling distance and WGS84 bounds (degrees).",
        key="cities/city_id",
        fields=[
            mlc.Field(id=f"cities/{k}", name=k, data_types=[_dtype(mlc, v)])
            for k, v in kinds.items()
        ],
        data=rows,
    )


def spatial_coverage(info: DatasetInfo) -> list[dict[str, Any]]:
    """schema.org ``spatialCoverage``: each city's WGS84 box and outline, and its CRS."""
    places = []
    for c in info.cities:
        west, south, east, north = c.bbox()
        places.append(
            {
                "@type": "sc:Place",
                "name": c.city_id,
                "geo": {
                    "@type": "sc:GeoShape",
                    "box": f"{south!r} {west!r} {north!r} {east!r}",
                    "polygon": " ".join(f"{lat!r} {lon!r}" for lon, lat in c.ring()),
                },
                "additionalProperty": [
                    {"@type": "sc:PropertyValue", "name": "crs", "value": c.crs_name},
                    {"@type": "sc:PropertyValue", "name": "gsd_m", "value": c.record.get("gsd_m")},
                ],
            }
        )
    return places


def build_metadata(
    mlc: Any,
    info: DatasetInfo,
    *,
    license: str,
    distribution: list[Any],
    record_sets: list[Any],
    url: str | None = None,
) -> Any:
    """The ``mlc.Metadata`` of a dataset: description, licence, citation, RAI fields and
    geospatial coverage around the given distribution and record sets."""
    desc = (
        "A UAV-to-satellite cross-view dataset for vision-only UAV localization and navigation "
        f"in the layout of Bearing-UAV-90K, built with bearing-data {__version__}"
        + (f": {info.description}" if info.description else ".")
        + " Licence: the imagery keeps the licence of its source."
    )
    with quiet(), _invalid(mlc):
        return mlc.Metadata(
            name=info.name,
            description=desc,
            license=[license],
            url=url,
            cite_as=CITATION,
            conforms_to=CONFORMS_TO,
            keywords=["uav", "cross-view geo-localization", "remote sensing", "heading"],
            distribution=distribution,
            record_sets=record_sets,
            extra_properties={"spatialCoverage": spatial_coverage(info)},
            **rai_statements(info),
        )


@contextmanager
def _invalid(mlc: Any) -> Iterator[None]:
    """An mlcroissant ValidationError as one DatasetError line (a bug of ours, not the user's)."""
    try:
        yield
    except mlc.ValidationError as exc:
        first = " ".join(str(exc).split())[:300]
        raise DatasetError(
            f"the Croissant document does not validate ({first})",
            "report this as a bearing-data bug, with the dataset's manifest.json",
        ) from None


def check_croissant(doc: dict[str, Any]) -> None:
    """Validate a Croissant document with ``mlcroissant`` (a DatasetError on any error)."""
    mlc = import_optional("mlcroissant")
    with quiet(), _invalid(mlc):
        mlc.Dataset(jsonld=doc)


def _image_globs(values: Sequence[str]) -> list[str]:
    """FileSet ``includes`` covering the files of a path column: ``top/**/*.ext``."""
    globs = set()
    for rel in values:
        p = PurePosixPath(rel)
        globs.add(f"{p.parts[0]}/**/*{p.suffix}" if len(p.parts) > 2 else f"{p.parent}/*{p.suffix}")
    return sorted(globs)


def _files_record_set(mlc: Any, name: str, file_set: str) -> Any:
    """``name``: path (relative to the root) and decoded image of every file of a FileSet."""
    src = mlc.Source
    return mlc.RecordSet(
        id=name,
        name=name,
        description=f"The image files of {file_set}, by path.",
        key=f"{name}/path",
        fields=[
            cr_field(
                mlc,
                name,
                "path",
                "string",
                src(file_set=file_set, extract=mlc.Extract(file_property="fullpath")),
            ),
            cr_field(
                mlc,
                name,
                "image",
                "image",
                src(file_set=file_set, extract=mlc.Extract(file_property="content")),
            ),
        ],
    )


def _table_fields(
    mlc: Any, info: DatasetInfo, rs: str, table: str, schema: str, refs: dict[str, str]
) -> list[Any]:
    """Every column of a CSV table as a typed field of ``rs``."""
    df = info.meta if table == layout.METADATA else info.tiles
    src = mlc.Source
    return [
        cr_field(
            mlc,
            rs,
            col,
            kind,
            src(file_object=table, extract=mlc.Extract(column=col)),
            column_description(schema, col),
            refs.get(col),
        )
        for col, kind in column_kinds(df, schema).items()
    ]


def _view(
    mlc: Any, info: DatasetInfo, view: str, column: str, files_rs: str, refs: dict[str, str]
) -> Any:
    """A view's record set: its image and every metadata column. Read from metadata.csv when
    every sample has the view, else from its image files joined to ``samples``."""
    src = mlc.Source
    complete = bool((info.meta[column] != "").all())
    desc = f"Samples with their {view} image ({column}) and every metadata.csv column."
    image = cr_field(
        mlc, view, "image", "image", src(field=f"{files_rs}/image"), f"The {view} image."
    )
    if complete:
        fields = _table_fields(
            mlc, info, view, layout.METADATA, "metadata", {column: f"{files_rs}/path", **refs}
        )
    else:
        kinds = column_kinds(info.meta, "metadata")
        fields = [
            cr_field(
                mlc,
                view,
                col,
                kind,
                src(field=f"samples/{col}"),
                column_description("metadata", col),
                refs.get(col),
            )
            for col, kind in kinds.items()
            if col != column
        ]
        fields.insert(
            0,
            cr_field(
                mlc,
                view,
                column,
                "string",
                src(field=f"{files_rs}/path"),
                column_description("metadata", column),
                f"samples/{column}",
            ),
        )
    return mlc.RecordSet(
        id=view, name=view, description=desc, key=f"{view}/sample_id", fields=[*fields, image]
    )


def dataset_croissant(root: Path, license: str, progress: Progress | None = None) -> dict[str, Any]:
    """The Croissant document of the dataset at ``root`` (paths relative to it), validated."""
    mlc = import_optional("mlcroissant")
    progress = progress or NULL_PROGRESS
    info = load_info(root)
    rels = [*info.tables, *(rel for c in info.cities for rel in c.files.values())]
    progress.start("hashing files", len(rels))
    distribution = []
    for rel in rels:
        distribution.append(file_object(mlc, root, rel))
        progress.advance(1)
    refs = {layout.SPLIT_COLUMN: "splits/name"} if info.has_split else {}
    record_sets = [splits_record_set(mlc, info.splits)] if info.has_split else []
    record_sets += [
        cities_record_set(mlc, info),
        mlc.RecordSet(
            id="samples",
            name="samples",
            description="Every row of metadata.csv: one sample, every column typed.",
            key="samples/sample_id",
            fields=_table_fields(mlc, info, "samples", layout.METADATA, "metadata", {}),
        ),
    ]
    folders = [(v, c, info.meta[c]) for v, c in info.views.items()]
    folders.append(("tiles", "path", info.tiles["path"]))
    for view, column, values in folders:
        file_set = f"{view}-images"
        filled = sorted({v for v in values if v})
        exts = sorted({encoding_format(v) for v in filled})
        distribution.append(
            mlc.FileSet(
                id=file_set, name=file_set, includes=_image_globs(filled), encoding_formats=exts
            )
        )
        files_rs = f"{view}-files"
        record_sets.append(_files_record_set(mlc, files_rs, file_set))
        if view == "tiles":
            desc = "Every row of tiles.csv (one remote-sensing tile) with its image."
            fields = _table_fields(
                mlc, info, "tiles", layout.TILES_TABLE, "tiles", {"path": f"{files_rs}/path"}
            )
            fields.append(
                cr_field(mlc, "tiles", "image", "image", mlc.Source(field=f"{files_rs}/image"))
            )
            record_sets.append(
                mlc.RecordSet(
                    id="tiles", name="tiles", description=desc, key="tiles/tile_id", fields=fields
                )
            )
        else:
            record_sets.append(_view(mlc, info, view, column, files_rs, refs))
    metadata = build_metadata(
        mlc, info, license=license, distribution=distribution, record_sets=record_sets
    )
    doc: dict[str, Any] = metadata.to_json()
    check_croissant(doc)
    return doc


def write_croissant(
    root: Path,
    out: Path | None = None,
    *,
    license: str = "other",
    progress: Progress | None = None,
) -> CroissantReport:
    """Write the Croissant document of ``root`` to ``out`` (default ``root/croissant.json``),
    atomically, after it validated."""
    out = out if out is not None else root / layout.CROISSANT
    check_output_path(out, "--out")
    doc = dataset_croissant(root, license, progress)
    write_atomic(out, json_bytes(doc, indent=True))
    notes = []
    if out.resolve().parent != root.resolve():
        notes.append(
            f"its paths are relative to the dataset root: put it at {root / layout.CROISSANT} "
            "to load the records with mlcroissant"
        )
    return CroissantReport(
        path=out,
        record_sets=[rs["name"] for rs in doc.get("recordSet", [])],
        files=sum(1 for d in doc.get("distribution", []) if d.get("@type") == "cr:FileObject"),
        file_sets=sum(1 for d in doc.get("distribution", []) if d.get("@type") == "cr:FileSet"),
        notes=notes,
    )
