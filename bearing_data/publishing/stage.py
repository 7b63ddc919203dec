"""The staged, Hub-ready folder: the card and the data of one format, and a marker for resume.

The staged bytes depend only on the dataset and the options (no timestamps; pyarrow writes
with fixed options), so staging the same dataset twice gives identical files. The marker
(:data:`STAGING_MARKER`, never uploaded) lists what was staged, so an interrupted upload can
be resumed from the folder without staging again.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from bearing_data.errors import OutputPathError, ParameterError
from bearing_data.estimate import Estimate, estimate_publish
from bearing_data.io.staging import check_output_root, safe_relpath, staged
from bearing_data.parallel import executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.publishing.arrow import import_pyarrow
from bearing_data.publishing.card import CardInput, card_text
from bearing_data.publishing.croissant import CROISSANT_FILE, hub_croissant
from bearing_data.publishing.imagefolder import stage_imagefolder
from bearing_data.publishing.options import PublishOptions
from bearing_data.publishing.parquet import stage_parquet
from bearing_data.publishing.source import (
    TILE_SLOTS,
    VIEWS,
    Part,
    Source,
    load_source,
    split_rows,
)

__all__ = [
    "STAGING_MARKER",
    "PublishReport",
    "check_out",
    "default_out",
    "publish_estimate",
    "resume_report",
    "stage_hub_folder",
]

#: Left in the staged folder (never uploaded): what was staged, for ``--resume``.
STAGING_MARKER = ".bearing-publish.json"


@dataclass
class PublishReport:
    """What :func:`~bearing_data.publishing.hub.publish` (or :func:`stage_hub_folder`) did."""

    root: Path
    out: Path
    repo_id: str
    fmt: str
    tiles: str
    parts: list[Part] = field(default_factory=list)
    files: dict[str, int] = field(default_factory=dict)  # staged path -> bytes (to upload)
    rows: int = 0  # sample rows written, over all views
    notes: list[str] = field(default_factory=list)
    validation: tuple[bool, int] | None = None
    seconds: float = 0.0
    uploaded: bool = False
    url: str | None = None
    estimate: Estimate | None = None  # the pre-flight estimate of the staged folder

    @property
    def file_count(self) -> int:
        return len(self.files)

    @property
    def total_bytes(self) -> int:
        return sum(self.files.values())


def default_out(root: Path) -> Path:
    """The default staging folder: ``{dataset}-hub`` next to the dataset."""
    resolved = root.resolve()
    return resolved.parent / f"{resolved.name}-hub"


def check_out(root: Path, out: Path) -> None:
    """An OutputPathError unless ``out`` is a new or empty folder outside the dataset."""
    check_output_root(out)
    r, o = root.resolve(), out.resolve()
    if o == r or r in o.parents:
        raise OutputPathError(
            f"staging folder '{out}' is inside the dataset '{root}'",
            "choose a folder outside the dataset for --out",
        )
    if o in r.parents:
        raise OutputPathError(
            f"staging folder '{out}' contains the dataset '{root}'", "choose a new, empty folder"
        )
    if out.is_dir() and any(out.iterdir()):
        raise OutputPathError(
            f"staging folder '{out}' is not empty",
            "choose a new or empty folder for --out, or pass --resume to upload a folder "
            "staged before",
        )


def publish_estimate(src: Source, options: PublishOptions) -> Estimate:
    """The pre-flight estimate of staging ``src``: per config/split, the bytes of the files
    it packs (Parquet) or copies (imagefolder), from the sizes the manifest records."""
    listed = src.manifest.get("files", {})
    sizes = {str(k): int(v.get("size", 0)) for k, v in listed.items() if isinstance(v, dict)}
    meta = src.meta

    def total(paths: list[str]) -> int:
        return sum(sizes.get(p, 0) for p in paths)

    parts: list[tuple[int, int, int]] = []
    for query_col in src.views.values():
        for rows in split_rows(src, query_col).values():
            part = meta.iloc[rows]
            files = [*part[query_col], *part["json_path"]]
            tiles = [p for slot in TILE_SLOTS for p in part[f"{slot}_path"]]
            if options.fmt == "imagefolder":
                distinct = {*part[query_col], *tiles}
                parts.append((len(part), len(distinct), total([*distinct, *part["json_path"]])))
                continue
            packed = total(files) + (total(tiles) if options.tiles == "embed" else 0)
            parts.append((len(part), 1, packed))
    if options.tiles_config:
        paths = list(src.tiles["path"])
        parts.append((len(paths), 1, total(paths)))
    return estimate_publish(
        parts, options.fmt, options.max_bytes, len(meta), options.scheduler, options.rows_per_group
    )


def _url(options: PublishOptions) -> str:
    """The Hub address of the repository (as :func:`~bearing_data.publishing.hub.repo_url`)."""
    return f"https://huggingface.co/datasets/{options.repo_id}"


def _listing(out: Path) -> dict[str, int]:
    files: dict[str, int] = {}
    for dirpath, dirnames, filenames in os.walk(out):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for name in filenames:
            if name.startswith(".bearing-"):  # the stage's own lock file
                continue
            p = Path(dirpath) / name
            rel = p.relative_to(out).as_posix()
            if rel != STAGING_MARKER:
                files[rel] = p.stat().st_size
    return dict(sorted(files.items()))


def stage_hub_folder(
    root: Path,
    out: Path,
    options: PublishOptions,
    *,
    validation: tuple[bool, int, bool] = (True, 0, False),
    progress: Progress | None = None,
    source: Source | None = None,
) -> PublishReport:
    """Write the Hub-ready folder for ``root`` into ``out`` (new or empty), all at once.

    ``validation`` (passed, problems, forced) is only reported in the card. Shards (and
    imagefolder splits) are work units run by ``options.scheduler`` (default: in this
    process); the staged bytes do not depend on it. ``source``: the dataset as
    :func:`~bearing_data.publishing.source.load_source` read it, if the caller has.
    """
    import_pyarrow()
    progress = progress or NULL_PROGRESS
    src = source or load_source(root)
    check_out(root, out)
    t0 = time.perf_counter()
    name = src.manifest.get("recipe", {}).get("name") or root.resolve().name
    report = PublishReport(
        root, out, options.repo_id, options.fmt, options.tiles, notes=list(src.notes)
    )
    with staged(out) as stage, executor(options.scheduler) as ex:
        dropped: list[str] = []
        if options.fmt == "parquet":
            parts, columns = stage_parquet(stage, src, ex, options, progress)
        else:
            parts, columns, dropped = stage_imagefolder(stage, src, ex, progress)
        card = CardInput(
            options=options,
            pretty_name=options.pretty_name or str(name),
            parts=parts,
            columns=columns,
            validation=validation,
            dropped=dropped,
            sizes=_listing(stage.path),
        )
        stage.write_text("README.md", card_text(src, card))
        stage.flush()
        if options.fmt == "parquet":
            doc = hub_croissant(
                root, stage.path, parts, columns, license=options.license, url=_url(options)
            )
            stage.write_bytes(CROISSANT_FILE, doc)
            stage.flush()
        else:
            report.notes.append(
                f"{CROISSANT_FILE} is written for --format parquet only (the imagefolder "
                "layout has no Croissant description yet)"
            )
        listing = _listing(stage.path)
        stage.write_json(
            STAGING_MARKER,
            {
                "format": "bearing-data hub staging",
                "version": 1,
                "repo_id": options.repo_id,
                "dataset": root.resolve().name,
                "publish_format": options.fmt,
                "files": listing,
            },
        )
    report.parts = parts
    report.files = listing
    report.rows = sum(p.rows for p in parts if p.config in VIEWS)
    report.seconds = time.perf_counter() - t0
    return report


def resume_report(root: Path, out: Path, repo_id: str) -> PublishReport:
    """The report of a folder staged before for ``repo_id``, checked file by file against
    its marker (an error if it is incomplete, changed or staged for another repository)."""
    marker = out / STAGING_MARKER
    try:
        data = json.loads(marker.read_text())
        files = {str(k): int(v) for k, v in data["files"].items()}
        staged_for, fmt = str(data["repo_id"]), str(data.get("publish_format", "parquet"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise OutputPathError(
            f"'{out}' is not a complete staging folder (no readable {STAGING_MARKER})",
            "stage again: drop --resume and give a new or empty --out",
        ) from None
    if staged_for != repo_id:
        raise ParameterError(
            f"'{out}' was staged for '{staged_for}', not '{repo_id}'",
            "give the same --repo-id, or stage again into a new folder",
        )
    for rel, size in files.items():
        p = out / safe_relpath(rel)
        if not p.is_file() or p.stat().st_size != size:
            raise OutputPathError(
                f"staged file '{rel}' is missing or changed in '{out}'",
                "stage again: drop --resume and give a new or empty --out",
            )
    return PublishReport(root, out, repo_id, fmt, "table", files=files)
