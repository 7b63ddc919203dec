"""Weather augmentation: rain, snow, fog and illumination on query images (``augment``).

Each condition is a small named spec of albumentations 2.0.8 transforms with parameter ranges
for 256 px patches at 0.25 m/px (a 64 m footprint seen from above). :func:`apply_weather` is
deterministic per seed: every transform of a condition gets its own seed through
albumentations' own ``set_random_seed`` (``A.Compose(seed=...)`` alone would give every child
transform the *same* stream, so brightness and gamma would move together), and the parameters
it actually drew (``save_applied_params=True``) come back as JSON-ready scalars.

:func:`augment_dataset` writes the paper's training protocol (20 % of the training samples each
for illumination, fog, rain and snow, at most one per sample) or an evaluation variant of a split
with every query under one condition. Seeds are per sample, ``SeedSequence(seed,
spawn_key=(key(sample_id), 0))``, so the result does not depend on sample order or worker count.

albumentations is optional (``pip install 'bearing-data[augment]'``) and imported only when an
image is augmented.
"""

from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path, PurePosixPath
from typing import Any

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.errors import (
    DatasetError,
    MissingDependencyError,
    ParameterError,
)
from bearing_data.manifest import read_manifest, update_manifest
from bearing_data.metadata import read_table, table_to_csv
from bearing_data.output import Stage, encode_image, json_bytes, read_image, staged
from bearing_data.parallel import Scheduler, executor
from bearing_data.progress import NULL_PROGRESS, Progress
from bearing_data.seeds import text_key

__all__ = [
    "ALBUMENTATIONS_VERSION",
    "CONDITIONS",
    "EVAL_CONDITIONS",
    "SPECS",
    "WEATHER_COLUMNS",
    "AugmentReport",
    "ConditionSpec",
    "TransformSpec",
    "add_fog_local",
    "apply_weather",
    "augment_dataset",
    "augmented_path",
    "dataset_weather_seed",
    "mixed_condition",
    "variant_table",
    "weather_seed",
]

#: The albumentations release the specs are written and tested against.
ALBUMENTATIONS_VERSION = "2.0.8"
#: The four weather conditions, in the paper's order.
CONDITIONS: tuple[str, ...] = ("illumination", "fog", "rain", "snow")
#: Test-set variants of the paper's robustness table: the four, one of them per sample, none.
EVAL_CONDITIONS: tuple[str, ...] = (*CONDITIONS, "mixed", "normal")
#: Columns the augmentation adds to metadata tables.
WEATHER_COLUMNS: tuple[str, ...] = ("weather", "weather_params", "weather_path")
#: Patch height the pixel sizes in the specs are given for (they scale with the image).
NOMINAL_SIZE = 256
#: Smallest image side the conditions accept.
MIN_SIZE = 8

SEED_DERIVATION = (
    "per sample: numpy.random.SeedSequence(seed, spawn_key=(key(sample_id), 0)), first 64-bit "
    "word; per condition: SeedSequence(sample_seed, spawn_key=(key(condition),)) gives one seed "
    "per albumentations transform; key = first 8 bytes (little-endian) of sha256(text)"
)
_VIEW_COLUMNS = {"sat": "sat_path", "uav": "uav_path"}
_VIEW_NAMES = {"sat": "satellite", "uav": "uav"}


@dataclass(frozen=True)
class TransformSpec:
    """One albumentations transform: its class name and constructor arguments (p is always 1).

    ``scale_px`` names integer arguments given in pixels of a 256 px patch; they are scaled to
    the image height and kept below it (RandomRain fails when ``drop_length >= height``).
    """

    name: str
    kwargs: dict[str, Any]
    scale_px: tuple[str, ...] = ()

    def build(self, height: int) -> Any:
        """The transform for an image of ``height`` rows."""
        alb = import_albumentations()
        kwargs = dict(self.kwargs)
        for key in self.scale_px:
            scaled = round(kwargs[key] * height / NOMINAL_SIZE)
            kwargs[key] = max(1, min(scaled, height - 1))
        cls = _local_fog_class() if self.name == "RandomFog" else getattr(alb, self.name)
        return cls(**kwargs, p=1.0)


def add_fog_local(
    img: NDArray[np.uint8],
    intensity: float,
    alpha_coef: float,
    positions: list[tuple[int, int]],
    radiuses: list[int],
) -> NDArray[np.uint8]:
    """albumentations 2.0.8's ``add_fog``, byte for byte, blending each particle over its
    bounding box only (the original copies and blends the whole image per particle:
    O(particles x pixels); outside a disc the blend returns the pixel unchanged)."""
    result = img.copy()
    height, width = result.shape[:2]
    alpha = alpha_coef * intensity
    for (x, y), r in zip(positions, radiuses, strict=True):
        x0, y0 = max(0, x - r - 1), max(0, y - r - 1)
        x1, y1 = min(width, x + r + 2), min(height, y + r + 2)
        if x0 >= x1 or y0 >= y1:
            continue
        sub = result[y0:y1, x0:x1]
        overlay = sub.copy()
        cv2.circle(overlay, (x - x0, y - y0), int(r), (255, 255, 255), -1)
        result[y0:y1, x0:x1] = cv2.addWeighted(overlay, alpha, sub, 1 - alpha, 0)
    blur = max(3, min(height, width) // 30)
    blur += 1 - blur % 2
    return np.asarray(cv2.GaussianBlur(result, (blur, blur), 0), dtype=np.uint8)


@cache
def _local_fog_class() -> Any:
    """albumentations' RandomFog (its parameters and seeding) drawn with :func:`add_fog_local`."""
    alb = import_albumentations()

    class RandomFog(alb.RandomFog):  # type: ignore[misc,name-defined]
        # Same class name: the applied parameters read "RandomFog", as they are its own.
        def apply(
            self,
            img: NDArray[np.uint8],
            particle_positions: list[tuple[int, int]],
            radiuses: list[int],
            intensity: float,
            **params: Any,
        ) -> NDArray[np.uint8]:
            return add_fog_local(img, intensity, self.alpha_coef, particle_positions, radiuses)

    return RandomFog


@dataclass(frozen=True)
class ConditionSpec:
    """A weather condition: the transforms applied, in order, all of them every time."""

    name: str
    description: str
    transforms: tuple[TransformSpec, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON form for the manifest."""
        return {
            "description": self.description,
            "transforms": [{"name": t.name, **_jsonable(t.kwargs)} for t in self.transforms],
        }


SPECS: dict[str, ConditionSpec] = {
    "illumination": ConditionSpec(
        "illumination",
        "brightness/contrast, exposure (gamma) and one or two cast-shadow polygons",
        (
            TransformSpec(
                "RandomBrightnessContrast",
                {"brightness_limit": (-0.3, 0.3), "contrast_limit": (-0.25, 0.25)},
            ),
            TransformSpec("RandomGamma", {"gamma_limit": (70, 150)}),
            TransformSpec(
                "RandomShadow",
                {
                    "shadow_roi": (0.0, 0.0, 1.0, 1.0),
                    "num_shadows_limit": (1, 2),
                    "shadow_dimension": 5,
                    "shadow_intensity_range": (0.3, 0.6),
                },
            ),
        ),
    ),
    "fog": ConditionSpec(
        "fog",
        "haze of overlapping translucent discs, densest at the centre",
        (TransformSpec("RandomFog", {"fog_coef_range": (0.3, 0.6), "alpha_coef": 0.1}),),
    ),
    "rain": ConditionSpec(
        "rain",
        "slanted grey streaks (20 px at 256 px), slight blur and darkening",
        (
            TransformSpec(
                "RandomRain",
                {
                    "slant_range": (-15.0, 15.0),
                    "drop_length": 20,
                    "drop_width": 1,
                    "drop_color": (200, 200, 200),
                    "blur_value": 3,
                    "brightness_coefficient": 0.8,
                    "rain_type": "heavy",
                },
                scale_px=("drop_length",),
            ),
        ),
    ),
    "snow": ConditionSpec(
        "snow",
        "snow cover: HLS lightness doubled where it is below a drawn threshold (bleach)",
        (
            TransformSpec(
                "RandomSnow",
                {"snow_point_range": (0.2, 0.4), "brightness_coeff": 2.0, "method": "bleach"},
            ),
        ),
    ),
}


def import_albumentations() -> Any:
    """Import albumentations (no update check), or say which extra installs it."""
    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    try:
        import albumentations
    except ImportError as exc:
        raise MissingDependencyError("albumentations", "augment") from exc
    return albumentations


def weather_seed(seed: int, sample_id: str) -> int:
    """The augmentation seed of one sample: ``SeedSequence(seed, spawn_key=(key(id), 0))``."""
    state = np.random.SeedSequence(seed, spawn_key=(text_key(sample_id, 8), 0)).generate_state(
        1, np.uint64
    )
    return int(state[0])


def _selection_rank(seed: int, sample_id: str) -> int:
    """Where a sample falls in the paper protocol's draw (a stream apart from its image seed)."""
    state = np.random.SeedSequence(seed, spawn_key=(text_key(sample_id, 8), 1)).generate_state(
        1, np.uint64
    )
    return int(state[0])


def mixed_condition(seed: int) -> str:
    """The condition the ``mixed`` variant gives a sample with this augmentation seed."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(text_key("mixed", 8),)))
    return CONDITIONS[int(rng.integers(len(CONDITIONS)))]


_CACHE = threading.local()


def _pipeline(condition: str, height: int) -> Any:
    """A Compose for ``condition`` at this image height, cached per thread (seeded per call)."""
    cache: dict[tuple[str, int], Any] = _CACHE.__dict__.setdefault("pipelines", {})
    key = (condition, height)
    if key not in cache:
        alb = import_albumentations()
        transforms = [t.build(height) for t in SPECS[condition].transforms]
        cache[key] = alb.Compose(transforms, p=1.0, seed=0, save_applied_params=True)
    return cache[key]


def _scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _jsonable(obj: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in obj.items()}


def _reduce_params(params: dict[str, Any]) -> dict[str, Any]:
    """The applied parameters as JSON scalars.

    Numbers and strings are kept; a list, a 1-D array or an array of points (n x k, k <= 4)
    becomes its length ``n_<key>``, and a list or 1-D array of numbers also its mean
    ``mean_<key>``; images and masks (larger arrays), ``shape`` and ``None`` are dropped.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        value = _scalar(value)
        if key == "shape" or value is None:
            continue
        if isinstance(value, bool | int | float | str):
            out[key] = value
        elif isinstance(value, list | tuple):
            out[f"n_{key}"] = len(value)
            try:
                arr = np.asarray(value)
            except ValueError:  # ragged: a list of shapes
                continue
            if arr.ndim == 1 and arr.size and np.issubdtype(arr.dtype, np.number):
                out[f"mean_{key}"] = float(arr.mean())
        elif isinstance(value, np.ndarray):
            if value.ndim == 1:
                out[f"n_{key}"] = int(value.size)
                if value.size and np.issubdtype(value.dtype, np.number):
                    out[f"mean_{key}"] = float(value.mean())
            elif value.ndim == 2 and value.shape[1] <= 4:
                out[f"n_{key}"] = int(value.shape[0])
    return out


def apply_weather(
    image: NDArray[np.uint8], condition: str, seed: int
) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """``image`` (RGB uint8, H x W x 3) under ``condition``; the parameters actually applied.

    ``mixed`` applies the condition :func:`mixed_condition` picks for ``seed``; ``normal``
    returns a copy and ``{}``. Same image, condition and seed: the same pixels and parameters.
    Parameters are ``{transform: {name: scalar}}``.
    """
    if condition == "normal":
        return image.copy(), {}
    if condition == "mixed":
        condition = mixed_condition(seed)
    if condition not in SPECS:
        raise ParameterError(
            f"unknown weather condition '{condition}'", f"choose from {', '.join(EVAL_CONDITIONS)}"
        )
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ParameterError(
            f"image of shape {image.shape} and type {image.dtype}", "give RGB uint8"
        )
    height, width = image.shape[:2]
    if min(height, width) < MIN_SIZE:
        raise ParameterError(
            f"image of {width}x{height} px is too small to augment",
            f"use images of at least {MIN_SIZE} px",
        )
    pipeline = _pipeline(condition, height)
    seq = np.random.SeedSequence(seed, spawn_key=(text_key(condition, 8),))
    seeds = seq.generate_state(len(pipeline.transforms) + 1, np.uint64)
    pipeline.set_random_seed(int(seeds[0]))
    for transform, s in zip(pipeline.transforms, seeds[1:], strict=True):
        transform.set_random_seed(int(s))  # an independent stream per transform
    data = pipeline(image=np.ascontiguousarray(image))
    params = {name: _reduce_params(p) for name, p in data["applied_transforms"]}
    return np.ascontiguousarray(data["image"], dtype=np.uint8), params


def augmented_path(rel: str, condition: str) -> str:
    """Where the ``condition`` version of image ``rel`` goes: beside it, ``{stem}.{cond}.{ext}``."""
    p = PurePosixPath(rel)
    return str(p.with_name(f"{p.stem}.{condition}{p.suffix}"))


def variant_table(condition: str) -> str:
    """The metadata table of an evaluation variant."""
    return f"weather/{condition}/metadata.csv"


def dataset_weather_seed(root: Path) -> int:
    """The seed a dataset is (or would be) augmented with: its last augment's, else the recipe's."""
    manifest = read_manifest(root)
    seed = manifest.get("augment", {}).get("seed")
    if seed is None:
        seed = manifest.get("seeds", {}).get("root_seed", manifest.get("recipe", {}).get("seed", 0))
    return int(seed)


# ------------------------------------------------------------------------------ datasets
@dataclass
class AugmentReport:
    """What an augment run wrote."""

    root: Path
    table: str
    counts: dict[str, int]
    images: int
    seconds: float = 0.0


@dataclass(frozen=True)
class _Task:
    sample_id: str
    src: str
    dst: str
    condition: str
    seed: int


def _run_task(root: Path, quality: int, task: _Task) -> tuple[bytes, dict[str, Any]]:
    """Read, augment and encode one image."""
    image, params = apply_weather(
        read_image(root / task.src, rgb=True, fix="rebuild the dataset"), task.condition, task.seed
    )
    fmt = PurePosixPath(task.dst).suffix.lstrip(".").lower().replace("jpeg", "jpg")
    return encode_image(image, fmt, quality), params


@dataclass(frozen=True)
class _Chunk:
    """A work unit: some augmentation tasks of one dataset."""

    root: Path
    quality: int
    tasks: tuple[_Task, ...]


def _run_chunk(chunk: _Chunk) -> list[tuple[bytes, dict[str, Any]]]:
    return [_run_task(chunk.root, chunk.quality, t) for t in chunk.tasks]


def _chunks(root: Path, quality: int, tasks: list[_Task], workers: int) -> list[_Chunk]:
    """Tasks in chunks: big enough to amortise the hand-off, small enough to balance workers."""
    size = max(1, min(64, len(tasks) // (4 * workers) or 1))
    return [_Chunk(root, quality, tuple(tasks[i : i + size])) for i in range(0, len(tasks), size)]


def _params_text(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True, separators=(",", ":")) if params else ""


def _weather_paths(table: pd.DataFrame) -> set[str]:
    if "weather_path" not in table.columns:
        return set()
    return {str(p) for p in table["weather_path"].dropna() if str(p)}


def _referenced(root: Path, skip: str) -> set[str]:
    """Augmented images that the dataset's tables other than ``skip`` point at."""
    names = [
        layout.METADATA,
        *sorted(str(p.relative_to(root)) for p in root.glob("weather/*/metadata.csv")),
    ]
    refs: set[str] = set()
    for name in names:
        if name != skip and (root / name).is_file():
            refs |= _weather_paths(read_table(root / name))
    return refs


def _select_rows(meta: pd.DataFrame, split: str) -> pd.DataFrame:
    if split == "all":
        return meta
    if "split" not in meta.columns:
        raise DatasetError(
            "metadata.csv has no 'split' column",
            "run 'bearing-data split DATASET' first, or pass --split all",
        )
    rows = meta[meta["split"].astype(str) == split]
    if rows.empty:
        present = ", ".join(sorted(meta["split"].dropna().astype(str).unique())) or "none"
        raise DatasetError(
            f"no samples in split '{split}' (splits: {present})", "choose one of them"
        )
    return rows


def _check_args(
    protocol: str, view: str, condition: str | None, seed: int | None, fraction: float, workers: int
) -> None:
    if protocol != "paper":
        raise ParameterError(f"unknown protocol '{protocol}'", "use --protocol paper")
    if view not in _VIEW_COLUMNS:
        raise ParameterError(f"unknown view '{view}'", "use --view sat or --view uav")
    if condition is not None and condition not in EVAL_CONDITIONS:
        raise ParameterError(
            f"unknown condition '{condition}'", f"choose from {', '.join(EVAL_CONDITIONS)}"
        )
    if not 0 < fraction <= 1 / len(CONDITIONS):
        raise ParameterError(
            f"--fraction {fraction} must be in (0, 0.25]",
            "each of the four conditions takes this share of the split, at most one per sample",
        )
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    if workers < 0:
        raise ParameterError(f"--workers is {workers}", "give 1 or more (0: all cores)")


def _assign(
    rows: pd.DataFrame, condition: str | None, seed: int, fraction: float
) -> dict[str, str]:
    """sample id -> condition of every sample that gets an augmented image."""
    sids = rows["sample_id"].astype(str)
    if condition is None:  # the paper protocol: disjoint shares, in a per-sample random order
        order = sorted(sids, key=lambda s: (_selection_rank(seed, s), s))
        k = round(fraction * len(order))
        return {sid: c for i, c in enumerate(CONDITIONS) for sid in order[i * k : (i + 1) * k]}
    if condition == "normal":
        return {}
    if condition == "mixed":
        return {sid: mixed_condition(weather_seed(seed, sid)) for sid in sids}
    return dict.fromkeys(sids, condition)


_Result = tuple[str, str, dict[str, Any]]  # condition, augmented image path, params
_NONE: _Result = ("none", "", {})


def _with_weather(table: pd.DataFrame, results: dict[str, _Result]) -> pd.DataFrame:
    """``table`` with the weather columns filled from ``results`` ("none" elsewhere)."""
    out = table.copy().reset_index(drop=True)
    got = [results.get(sid, _NONE) for sid in out["sample_id"].astype(str)]
    out["weather"] = [r[0] for r in got]
    out["weather_params"] = [_params_text(r[2]) for r in got]
    out["weather_path"] = [r[1] for r in got]
    return out


def _update_sample_jsons(
    stage: Stage, table: pd.DataFrame, results: dict[str, _Result], view: str, seed: int
) -> None:
    """Give every sample's JSON its ``weather`` object; rewrite only the ones that change."""
    for sid, rel in zip(
        table["sample_id"].astype(str), table["json_path"].astype(str), strict=True
    ):
        cond, path, params = results.get(sid, _NONE)
        weather = {
            "condition": cond,
            "params": params,
            "image_path": path or None,
            "view": _VIEW_NAMES[view],
            "seed": weather_seed(seed, sid) if path else None,
        }
        record = json.loads((stage.root / rel).read_text())
        if record.get("weather") != weather:
            record["weather"] = weather
            stage.write_bytes(rel, json_bytes(record))


def _manifest_section(seed: int, condition: str | None, run: dict[str, Any]) -> dict[str, Any]:
    section: dict[str, Any] = {
        "seed": seed,
        "seed_derivation": SEED_DERIVATION,
        "library": f"albumentations=={ALBUMENTATIONS_VERSION}",
        "conditions": {name: spec.to_dict() for name, spec in SPECS.items()},
    }
    if condition is None:
        section["paper"] = run
    else:
        section["variants"] = {condition: run}
    return section


def _resolve_seed(root: Path, seed: int | None) -> int:
    """The requested seed, or the dataset's; refuse one that differs from an earlier run's."""
    previous = read_manifest(root).get("augment", {}).get("seed")
    if seed is None:
        return dataset_weather_seed(root)
    if previous is not None and int(previous) != seed:
        raise ParameterError(
            f"the dataset was augmented with seed {previous}, not {seed}",
            f"augmented images are shared between runs: use --seed {previous} or rebuild",
        )
    return seed


def augment_dataset(
    root: Path,
    *,
    protocol: str = "paper",
    split: str | None = None,
    view: str = "sat",
    condition: str | None = None,
    seed: int | None = None,
    fraction: float = 0.2,
    workers: int = 1,
    progress: Progress | None = None,
    scheduler: Scheduler | None = None,
) -> AugmentReport:
    """Augment a dataset's query images (``view``) with weather; tiles are never touched.

    Without ``condition``: the paper protocol on ``split`` (default ``train``): disjoint
    ``fraction`` shares of the split for illumination, fog, rain and snow get an augmented
    image beside the original; metadata.csv gains ``weather``, ``weather_params`` and
    ``weather_path`` and each per-sample JSON a ``weather`` object. With ``condition``: an
    evaluation variant of ``split`` (default ``test``), every query under that condition, in
    ``weather/{condition}/metadata.csv`` (metadata.csv unchanged). ``split="all"`` uses every
    sample and needs no split column. ``seed`` defaults to the dataset's recipe seed.
    """
    t0 = time.perf_counter()
    _check_args(protocol, view, condition, seed, fraction, workers)
    progress = progress or NULL_PROGRESS
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "run 'bearing-data build' first",
        )
    split = split or ("train" if condition is None else "test")
    meta = read_table(root / layout.METADATA)
    column = _VIEW_COLUMNS[view]
    if column not in meta.columns:
        raise DatasetError(
            f"metadata.csv has no '{column}' column: the dataset has no {view} views",
            "render UAV views first, or use --view sat",
        )
    seed = _resolve_seed(root, seed)
    rows = _select_rows(meta, split)
    has_view = rows[column].fillna("").astype(str).str.len() > 0
    rows = rows[has_view]  # with --view uav, only the samples that have a UAV view
    if rows.empty:
        raise DatasetError(
            f"no sample of split '{split}' has a {view} view",
            "render or attach UAV views for them first, or use --view sat",
        )
    quality = int(read_manifest(root).get("recipe", {}).get("output", {}).get("jpeg_quality", 95))
    src_of = dict(zip(rows["sample_id"].astype(str), rows[column].astype(str), strict=True))
    tasks = [
        _Task(sid, src_of[sid], augmented_path(src_of[sid], c), c, weather_seed(seed, sid))
        for sid, c in sorted(_assign(rows, condition, seed, fraction).items())
    ]
    table_name = layout.METADATA if condition is None else variant_table(condition)
    old_table = root / table_name
    old_paths = _weather_paths(read_table(old_table)) if old_table.is_file() else set()
    keep = _referenced(root, skip=table_name) | {t.dst for t in tasks}
    stale = sorted(old_paths - keep)

    results: dict[str, _Result] = {}
    scheduler = scheduler or Scheduler(workers=workers)
    with staged(root) as stage, executor(scheduler) as ex:
        progress.start(f"augment {condition or protocol}", len(tasks))
        chunks = _chunks(root, quality, tasks, scheduler.n_workers)

        def done(i: int, out: list[tuple[bytes, dict[str, Any]]]) -> None:
            chunk = chunks[i].tasks
            stage.write_many((t.dst, data) for t, (data, _) in zip(chunk, out, strict=True))
            for t, (_, params) in zip(chunk, out, strict=True):
                results[t.sample_id] = (t.condition, t.dst, params)
            progress.advance(len(chunk))

        ex.map(_run_chunk, chunks, done, collect=False)
        results = {t.sample_id: results[t.sample_id] for t in tasks}  # task order, not arrival

        if condition is None:
            table = _with_weather(meta, results)
            _update_sample_jsons(stage, table, results, view, seed)
        else:
            table = _with_weather(rows, results)
            table["target_path"] = [
                p or s for p, s in zip(table["weather_path"], table[column], strict=True)
            ]
        stage.write_text(table_name, table_to_csv(table))

        counts = dict.fromkeys((*CONDITIONS, "none"), 0)
        for cond in table["weather"]:
            counts[str(cond)] += 1
        run: dict[str, Any] = {"split": split, "view": view, "table": table_name}
        if condition is None:
            run |= {"protocol": protocol, "fraction": fraction}
        run |= {"counts": counts, "images": len(tasks)}
        update_manifest(stage, {"augment": _manifest_section(seed, condition, run)})
        if stale:  # augmented images no table points at any more leave the file list
            manifest = json.loads((stage.path / layout.MANIFEST).read_text())
            for rel in stale:
                manifest["files"].pop(rel, None)
            stage.write_json(layout.MANIFEST, manifest)
    for rel in stale:
        (root / rel).unlink(missing_ok=True)
    return AugmentReport(root, table_name, counts, len(tasks), time.perf_counter() - t0)
