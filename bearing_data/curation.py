"""Curation scores per sample, and flagging or dropping samples by them (``score``, ``curate``).

The paper puts most localisation failures in feature-sparse areas (forest, water, fields);
these columns of ``metadata.csv`` measure that, per sample:

* ``texture``: **texture density**, the mean Sobel gradient magnitude of the satellite-view
  patch (``sat_path``) decoded in grey, in grey levels per pixel (a 3x3 Sobel response divided
  by 8, so a ramp of slope 1 scores 1). A flat patch scores 0; on the demo city open water
  scores 1.1 to 1.5, houses and gardens about 7, dense streets about 9 (median 6.9, 5th
  percentile 2.8 over its 4,900 patches). The gradient mean is used rather
  than a keypoint count (e.g. FAST corners): it is continuous, needs no detector threshold,
  does not saturate on busy patches, and measures what a dense CNN backbone (the model's
  VGG-16) sees rather than what a sparse matcher would pick. It reads the satellite patch, not
  the UAV view, so weather or rendering does not change a location's score.
* ``nodata_fraction`` (written at build): the share of the footprint on nodata pixels.
* ``dup_group``: **near-duplicate groups**. Two samples of *different* blocks of one city are
  near-duplicates when their centres lie within ``distance`` px (:data:`DUP_DISTANCE_PX`,
  16 px = 4 m at 0.25 m/px, 1/16 of a 256 px patch) and their headings within ``heading``
  degrees (:data:`DUP_HEADING_DEG`, 10 degrees): their views then overlap by about 80 %
  (IoU), while they carry different block labels. Groups are the connected components of that
  relation, numbered from 0 in order of their first sample; ``-1`` = no near-duplicate.
  Pairs are found with a grid of ``distance`` px cells (each sample meets only the samples of
  its own and the eight neighbouring cells), vectorised with pandas merges.

:func:`curate_dataset` flags (``flag`` column: ``low_texture``, ``nodata``, ``;``-separated,
empty = kept) or drops the samples below ``min_texture`` or above ``max_nodata`` and reports
how many per city and block.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from bearing_data import layout
from bearing_data.defaults import DUP_DISTANCE_PX, DUP_HEADING_DEG
from bearing_data.errors import DatasetError, ImageReadError, ParameterError
from bearing_data.geometry import angle_difference
from bearing_data.io.codecs import decode_image, write_atomic
from bearing_data.io.manifest import read_manifest, update_manifest
from bearing_data.io.staging import Stage, check_output_path, staged
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.misregistration import (
    MISREGISTRATION_DEFINITION,
    misregistration_summary,
    misregistration_table,
)
from bearing_data.progress import NULL_PROGRESS, Progress

__all__ = [
    "DUP_DISTANCE_PX",
    "DUP_HEADING_DEG",
    "TEXTURE_DEFINITION",
    "CurationReport",
    "ScoreReport",
    "curate_dataset",
    "near_duplicate_groups",
    "near_duplicate_pairs",
    "patch_texture",
    "score_dataset",
    "texture_density",
    "texture_scores",
]

TEXTURE_DEFINITION = (
    "mean Sobel gradient magnitude (3x3, divided by 8) of the grey satellite-view patch, grey "
    "levels per pixel"
)
#: ``flag`` values by (low texture) + 2 * (too much nodata).
_REASONS = np.array(["", "low_texture", "nodata", "low_texture;nodata"], dtype=object)


# ----------------------------------------------------------------------------- texture


def texture_density(gray: NDArray[np.uint8]) -> float:
    """Mean gradient magnitude of a grey image, in grey levels per pixel (0 when flat)."""
    g = np.asarray(gray, dtype=np.float32)
    dx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    dy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return float(cv2.magnitude(dx, dy).mean()) / 8.0


def patch_texture(data: bytes, name: str = "patch") -> float:
    """:func:`texture_density` of an encoded (JPEG/PNG) image, decoded in grey."""
    gray = decode_image(data, cv2.IMREAD_GRAYSCALE)
    if gray is None:
        raise ImageReadError(name, "OpenCV could not decode it", "run 'bearing-data validate'")
    return texture_density(np.asarray(gray, dtype=np.uint8))


def texture_scores(
    root: Path,
    paths: Sequence[str],
    *,
    threads: int | None = None,
    progress: Progress | None = None,
) -> NDArray[np.float64]:
    """Texture density of every image (dataset-relative ``paths``), read on a few threads
    (file reads, JPEG decoding and Sobel release the GIL)."""

    def one(rel: str) -> float:
        try:
            data = (root / rel).read_bytes()
        except OSError as exc:
            raise ImageReadError(root / rel, exc.strerror or str(exc)) from exc
        return patch_texture(data, str(root / rel))

    out = np.empty(len(paths), dtype=np.float64)
    chunk = 512
    with ThreadPoolExecutor(max_workers=threads or min(4, os.cpu_count() or 1)) as pool:
        for start in range(0, len(paths), chunk):
            part = paths[start : start + chunk]
            out[start : start + len(part)] = list(pool.map(one, part))
            if progress is not None:
                progress.advance(len(part))
    return out


# ----------------------------------------------------------------------------- near-duplicates


def near_duplicate_pairs(
    city: Iterable[Any],
    block: Iterable[Any],
    u: ArrayLike,
    v: ArrayLike,
    heading_deg: ArrayLike,
    *,
    distance: float = DUP_DISTANCE_PX,
    heading: float = DUP_HEADING_DEG,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs (i < j) of near-duplicate samples: same city, different block, centres within
    ``distance`` px and headings within ``heading`` degrees. ``city`` and ``block`` are any
    labels (a block label needs to be unique within its city only)."""
    if not distance > 0 or not heading >= 0:
        raise ParameterError(
            f"near-duplicate distance {distance} px and heading {heading} deg",
            "give a distance above 0 and a heading of 0 or more",
        )
    x, y = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    cities = [str(c) for c in city]
    cells = pd.DataFrame(
        {
            "i": np.arange(len(x)),
            "c": pd.factorize(np.array(cities, dtype=object))[0],
            "gx": np.floor(x / distance).astype(np.int64),
            "gy": np.floor(y / distance).astype(np.int64),
        }
    )
    found = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            other = cells.assign(gx=cells["gx"] + dx, gy=cells["gy"] + dy)
            pairs = cells.merge(other, on=["c", "gx", "gy"], suffixes=("", "_j"))
            found.append(pairs.loc[pairs["i"] < pairs["i_j"], ["i", "i_j"]].to_numpy())
    both = np.concatenate(found) if found else np.zeros((0, 2), dtype=np.int64)
    i, j = both[:, 0], both[:, 1]
    labels = [f"{c}|{b}" for c, b in zip(cities, block, strict=True)]
    blocks = pd.factorize(np.array(labels, dtype=object))[0]
    h = np.asarray(heading_deg, dtype=float)
    keep = (blocks[i] != blocks[j]) & (np.hypot(x[i] - x[j], y[i] - y[j]) <= distance)
    keep &= angle_difference(h[i], h[j]) <= heading
    order = np.lexsort((j[keep], i[keep]))
    return i[keep][order].astype(np.intp), j[keep][order].astype(np.intp)


def _components(n: int, i: NDArray[np.intp], j: NDArray[np.intp]) -> NDArray[np.intp]:
    """Connected components of a graph on ``n`` nodes: each node's smallest member index
    (minimum-label propagation with pointer jumping, vectorised)."""
    labels = np.arange(n, dtype=np.intp)
    while True:
        new = labels.copy()
        low = np.minimum(labels[i], labels[j])
        np.minimum.at(new, labels[i], low)  # hook each root to the smaller root it meets
        np.minimum.at(new, labels[j], low)
        np.minimum.at(new, i, low)
        np.minimum.at(new, j, low)
        while not np.array_equal(jumped := new[new], new):
            new = jumped
        if np.array_equal(new, labels):
            return labels
        labels = new


def near_duplicate_groups(
    table: pd.DataFrame, *, distance: float = DUP_DISTANCE_PX, heading: float = DUP_HEADING_DEG
) -> NDArray[np.int64]:
    """``dup_group`` of every row of a metadata table (``city_id``, ``block_x``, ``block_y``,
    ``u``, ``v``, ``heading_deg``): groups numbered from 0 by first row; -1 for no duplicate."""
    block = table["block_x"].astype(str) + "_" + table["block_y"].astype(str)
    i, j = near_duplicate_pairs(
        table["city_id"].astype(str), block, table["u"], table["v"], table["heading_deg"],
        distance=distance, heading=heading,
    )  # fmt: skip
    out = np.full(len(table), -1, dtype=np.int64)
    if len(i):
        roots = _components(len(table), i, j)
        members = np.unique(np.concatenate([i, j]))
        out[members] = np.searchsorted(np.unique(roots[members]), roots[members])
    return out


# ----------------------------------------------------------------------------- datasets


def _metadata(root: Path) -> pd.DataFrame:
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "build one with 'bearing-data build'",
        )
    meta = read_table(root / layout.METADATA)
    if meta.empty:
        raise DatasetError(f"'{root / layout.METADATA}' has no samples", "sample the dataset first")
    return meta


@dataclass(frozen=True)
class ScoreReport:
    """What :func:`score_dataset` wrote: per-city texture quantiles and near-duplicate counts."""

    root: Path
    samples: int
    cities: pd.DataFrame
    groups: int
    duplicates: int
    seconds: float
    #: Image-vs-query shift (metres): over every block, and per city; None without a query.
    misregistration: dict[str, Any] | None = None
    misregistration_cities: pd.DataFrame | None = None


def score_dataset(
    root: Path,
    *,
    distance: float = DUP_DISTANCE_PX,
    heading: float = DUP_HEADING_DEG,
    threads: int | None = None,
    progress: Progress | None = None,
) -> ScoreReport:
    """Compute ``texture`` and ``dup_group`` for every sample and write them into metadata.csv
    (staged; the manifest records the definitions and the new file hash); for the cities with
    a query image, the image-vs-query shift of every block into ``misregistration.csv`` and its
    summary into the manifest (:mod:`bearing_data.misregistration`). ``threads`` reading
    patches: None or 0 for up to 4."""
    if threads is not None and threads < 0:
        raise ParameterError(f"--threads is {threads}", "give 0 (up to 4) or more")
    t0 = time.perf_counter()
    progress = progress or NULL_PROGRESS
    meta = _metadata(root)
    progress.start("scoring", len(meta))
    groups = near_duplicate_groups(meta, distance=distance, heading=heading)
    paths = meta["sat_path"].astype(str).tolist()
    texture = texture_scores(root, paths, threads=threads or None, progress=progress)
    meta["texture"] = texture
    meta["dup_group"] = groups
    n_groups = int(groups.max()) + 1 if len(groups) else 0
    section = {
        "texture": TEXTURE_DEFINITION,
        "texture_source": "sat_path",
        "dup_distance_px": float(distance),
        "dup_heading_deg": float(heading),
        "dup_groups": n_groups,
    }
    duplicates = int((groups >= 0).sum())
    section["dup_samples"] = duplicates
    shifts = misregistration_table(root, progress)  # cities with a query image only
    overall = per_city = None
    if shifts is not None:
        overall, per_city = misregistration_summary(shifts)
        section["misregistration"] = {
            "table": layout.MISREGISTRATION,
            "definition": MISREGISTRATION_DEFINITION,
            **overall,
        }
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(meta))
        if shifts is not None:
            stage.write_text(layout.MISREGISTRATION, table_to_csv(shifts))
        update_manifest(stage, {"scores": section})
    q = meta.groupby("city_id")["texture"].quantile(np.array([0.05, 0.5, 0.95])).unstack()
    cities = pd.DataFrame(
        {
            "samples": meta.groupby("city_id").size(),
            "texture_p5": q[0.05],
            "texture_median": q[0.5],
            "texture_p95": q[0.95],
            "dup_samples": meta.assign(d=groups >= 0).groupby("city_id")["d"].sum(),
        }
    ).reset_index()
    return ScoreReport(root, len(meta), cities, n_groups, duplicates,
                       time.perf_counter() - t0, overall, per_city)  # fmt: skip


@dataclass(frozen=True)
class CurationReport:
    """How many samples :func:`curate_dataset` flagged or dropped, per city and per block."""

    root: Path
    samples: int
    flagged: int
    dropped: int
    cities: pd.DataFrame
    blocks: pd.DataFrame
    seconds: float
    #: The ``top`` blocks with the most flags (most first), and where the block table went.
    most_flagged: pd.DataFrame
    report: Path | None = None


def _flags(
    meta: pd.DataFrame, min_texture: float | None, max_nodata: float | None
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    n = len(meta)
    low = np.zeros(n, dtype=bool)
    nodata = np.zeros(n, dtype=bool)
    if min_texture is not None:
        if "texture" not in meta.columns:
            raise DatasetError(
                "metadata.csv has no 'texture' column", "run 'bearing-data score DATASET' first"
            )
        low = pd.to_numeric(meta["texture"], errors="coerce").to_numpy(float) < min_texture
    if max_nodata is not None:
        nodata = meta["nodata_fraction"].to_numpy(float) > max_nodata
    return low, nodata


def _counts(meta: pd.DataFrame, keys: list[str], flagged: NDArray[np.bool_],
            low: NDArray[np.bool_], nodata: NDArray[np.bool_]) -> pd.DataFrame:  # fmt: skip
    parts = meta[keys].assign(samples=1, flagged=flagged, low_texture=low, nodata=nodata)
    out = parts.groupby(keys, sort=True).sum().reset_index()
    return out.astype({c: "int64" for c in ("samples", "flagged", "low_texture", "nodata")})


def curate_dataset(
    root: Path,
    *,
    min_texture: float | None = None,
    max_nodata: float | None = None,
    drop: bool = False,
    report: Path | None = None,
    top: int = 10,
) -> CurationReport:
    """Flag (``flag`` column) or, with ``drop``, remove the samples whose texture is below
    ``min_texture`` or whose nodata fraction is above ``max_nodata``.

    Dropping removes the rows from metadata.csv and from ``splits/{train,val,test}.csv``, and
    updates the manifest's counts; the samples' files stay (listed in the manifest). ``report``
    receives the per-block counts as CSV; the report lists the ``top`` blocks with most flags.
    """
    if report is not None:
        check_output_path(report, "--report")
    if min_texture is None and max_nodata is None:
        raise ParameterError("no curation rule given", "pass --min-texture and/or --max-nodata")
    if max_nodata is not None and not 0 <= max_nodata <= 1:
        raise ParameterError(f"--max-nodata {max_nodata} is not in [0, 1]", "give a share")
    if top < 0:
        raise ParameterError(f"--top is {top}", "give 0 or more")
    t0 = time.perf_counter()
    meta = _metadata(root)
    low, nodata = _flags(meta, min_texture, max_nodata)
    flagged = low | nodata
    report_keys = ["city_id", "block_x", "block_y"]
    blocks = _counts(meta, report_keys, flagged, low, nodata)
    cities = _counts(meta, ["city_id"], flagged, low, nodata)
    kept = meta[~flagged].drop(columns=["flag"], errors="ignore") if drop else meta
    if not drop:
        meta["flag"] = _REASONS[low.astype(np.intp) + 2 * nodata.astype(np.intp)]
    section: dict[str, Any] = {
        "curation": {
            "min_texture": min_texture,
            "max_nodata": max_nodata,
            "drop": drop,
            "flagged": int(flagged.sum()),
            "dropped": int(flagged.sum()) if drop else 0,
        }
    }
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(kept))
        if drop:
            section |= _drop_sections(root, stage, kept)
        update_manifest(stage, section)
    dropped = int(flagged.sum()) if drop else 0
    if report is not None:
        report.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(report, table_to_csv(blocks).encode())
    worst = blocks[blocks["flagged"] > 0].sort_values(
        ["flagged", "city_id", "block_y", "block_x"], ascending=[False, True, True, True]
    )
    return CurationReport(root, len(meta), int(flagged.sum()), dropped, cities, blocks,
                          time.perf_counter() - t0, worst.head(top), report)  # fmt: skip


def _drop_sections(root: Path, stage: Stage, kept: pd.DataFrame) -> dict[str, Any]:
    """Stage the split files without the dropped samples; the manifest counts of what is kept."""
    ids = set(kept["sample_id"].astype(str))
    for name in layout.SPLITS:
        rel = layout.split_table(name)
        if (root / rel).is_file():
            split = pd.read_csv(root / rel, dtype=str, keep_default_na=False)
            stage.write_text(rel, table_to_csv(split[split["sample_id"].isin(ids)]))
    per_city = kept["city_id"].astype(str).value_counts().to_dict()
    old = read_manifest(root).get("cities", {})
    return {
        "counts": {"metadata": len(kept)},
        "cities": {cid: {"samples": int(per_city.get(cid, 0))} for cid in old},
    }
