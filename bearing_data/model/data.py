"""Training and inference data: metadata rows to the five images and the targets.

:class:`SampleTable` reads the rows of one split from a bearing-data dataset (``metadata.csv``,
or a variant table such as ``weather/fog/metadata.csv``) or from a reference-layout
``metadata.csv`` (paths absolute or relative to the export root), and resolves every image
path. :class:`BearingDataset` is a ``torch.utils.data.Dataset`` over it: item ``i`` is the query,
its block's four tiles p1..p4, the position target (x_norm, y_norm) and the heading target
(x_cosa, y_sina). Images are decoded once (RGB, resized to the model's input size with area
interpolation) and kept as uint8; tiles are shared by every sample of a block.

:meth:`BearingDataset.__getitems__` returns a whole batch with each distinct tile once
(``tiles`` ``(M, 3, S, S)`` plus ``tile_index`` ``(B, 4)``), and :class:`BlockBatchSampler`
draws batches of whole blocks so that samples share tiles.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
import torch
from numpy.typing import NDArray
from torch import Tensor
from torch.utils.data import Dataset, Sampler

from bearing_data import layout
from bearing_data.dataset import select_split
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.evaluation.dataset import EvalDataset
from bearing_data.io.codecs import read_image

__all__ = [
    "REFERENCE_SPLIT",
    "Batch",
    "BearingDataset",
    "BlockBatchSampler",
    "SampleTable",
    "bgr_to_input",
    "load_many",
    "load_rgb",
    "rotate_batch90",
    "to_tensor",
]

#: Shares of the deterministic random split used for a reference-layout table without a
#: ``split`` column (the authors' ratios; not their exact permutation).
REFERENCE_SPLIT = (("train", 0.85), ("val", 0.05), ("test", 0.10))
_VIEW_COLUMNS = {
    "target": "target_path",
    "sat": "sat_path",
    "uav": "uav_path",
    "query": "query_path",
}
_TILE_COLUMNS = ("p1_path", "p2_path", "p3_path", "p4_path")
_LABELS = ("x_norm", "y_norm", "x_cosa", "y_sina")


def load_rgb(path: Path, size: int) -> NDArray[np.uint8]:
    """An image file as RGB uint8 ``(size, size, 3)`` (area interpolation when shrinking)."""
    return bgr_to_input(read_image(path), size)


def bgr_to_input(img: NDArray[np.uint8], size: int) -> NDArray[np.uint8]:
    """A BGR image as the model's RGB uint8 input of ``size`` px."""
    if img.shape[0] != size or img.shape[1] != size:
        shrink = img.shape[0] > size
        img = np.asarray(
            cv2.resize(
                img, (size, size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
            ),
            dtype=np.uint8,
        )
    return np.ascontiguousarray(img[:, :, ::-1])


def to_tensor(images: NDArray[np.uint8]) -> Tensor:
    """uint8 ``(N, S, S, 3)`` to float ``(N, 3, S, S)`` in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float().div_(255.0)


@dataclass(frozen=True)
class SampleTable:
    """One split's samples with resolved image paths and targets (no images loaded)."""

    sample_ids: list[str]
    query_paths: list[Path]
    tile_paths: list[Path]  # distinct tiles
    tile_index: NDArray[np.int64]  # (N, 4) into tile_paths
    block_keys: list[tuple[str, int, int]]
    targets: NDArray[np.float32]  # (N, 4): x_norm, y_norm, x_cosa, y_sina
    metres_per_unit: NDArray[np.float64]  # (N,) metres per position unit; NaN when unknown
    city_ids: list[str]

    def __len__(self) -> int:
        return len(self.sample_ids)

    @classmethod
    def from_source(
        cls,
        source: Path | str,
        split: str = "train",
        *,
        view: str = "target",
        weather: bool = False,
        table: str | None = None,
        path_root: Path | None = None,
    ) -> SampleTable:
        """Rows of ``split`` from a dataset folder or a reference-layout ``metadata.csv``."""
        source = Path(source)
        if view not in _VIEW_COLUMNS:
            raise ParameterError(f"view '{view}' is unknown", "use target, sat, uav or query")
        if source.is_file() and source.suffix.lower() == ".csv":
            return cls._from_reference(source, split, view, path_root)
        return cls._from_dataset(source, split, view, weather, table)

    @classmethod
    def _from_dataset(
        cls, root: Path, split: str, view: str, weather: bool, table: str | None
    ) -> SampleTable:
        ds = EvalDataset(root)
        name = table or layout.METADATA
        path = root / name
        if not path.is_file():
            raise DatasetError(f"'{path}' is missing", "build the dataset (or its variant) first")
        from bearing_data.io.tables import read_table

        meta = ds.metadata if table is None else read_table(path)
        rows = select_split(meta, split).reset_index(drop=True)
        column = _VIEW_COLUMNS[view]
        if column not in rows.columns:
            raise DatasetError(
                f"{name} has no '{column}' column (no {view} views)", "use --view target or sat"
            )
        has_view = rows[column].fillna("").astype(str).str.len() > 0
        if not has_view.any():
            raise DatasetError(f"no sample of split '{split}' has a {view} view ({column})")
        rows = rows[has_view].reset_index(drop=True)  # UAV views may exist for some samples
        query = rows[column].astype(str).tolist()
        if weather and "weather_path" in rows.columns:
            wp = rows["weather_path"].fillna("").astype(str).tolist()
            query = [w if w and w != "nan" else q for w, q in zip(wp, query, strict=True)]
        mpu = np.array(
            [
                ds.city(str(c)).norm_unit * float(g)
                for c, g in zip(rows["city_id"], rows["gsd_m"], strict=True)
            ],
            dtype=np.float64,
        )
        keys = [
            (str(c), int(x), int(y))
            for c, x, y in zip(rows["city_id"], rows["block_x"], rows["block_y"], strict=True)
        ]
        return cls._build(rows, [root / q for q in query], root, keys, mpu)

    @classmethod
    def _from_reference(
        cls, csv: Path, split: str, view: str, path_root: Path | None
    ) -> SampleTable:
        try:
            meta = pd.read_csv(csv, keep_default_na=False, na_values=[""])
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise DatasetError(f"cannot read '{csv}': {exc}") from exc
        need = [*_TILE_COLUMNS, _VIEW_COLUMNS[view], *_LABELS, "block_x", "block_y"]
        missing = [c for c in need if c not in meta.columns]
        if missing:
            raise DatasetError(
                f"'{csv}' lacks column(s) {', '.join(missing)}",
                "give a reference-layout metadata.csv (bearing-data export-reference)",
            )
        if "split" not in meta.columns and split != "all":
            rng = np.random.default_rng(42)
            order = rng.permutation(len(meta))
            labels = np.empty(len(meta), dtype=object)
            start = 0
            for i, (name, share) in enumerate(REFERENCE_SPLIT):
                stop = (
                    len(meta) if i == len(REFERENCE_SPLIT) - 1 else start + round(share * len(meta))
                )
                labels[order[start:stop]] = name
                start = stop
            meta = meta.assign(split=labels)
        rows = select_split(meta, split).reset_index(drop=True)
        column = _VIEW_COLUMNS[view]
        base = path_root or _reference_root(csv, str(rows[column].iloc[0]))
        query = [_resolve(base, p) for p in rows[column].astype(str)]
        city = (
            rows["city_id"].astype(str)
            if "city_id" in rows.columns
            else pd.Series(["?"] * len(rows))
        )
        keys = [
            (str(c), int(x), int(y))
            for c, x, y in zip(city, rows["block_x"], rows["block_y"], strict=True)
        ]
        mpu = (
            rows["gsd_m"].to_numpy(np.float64) * 128.0
            if "gsd_m" in rows.columns
            else np.full(len(rows), math.nan)
        )
        return cls._build(rows, query, base, keys, mpu)

    @classmethod
    def _build(
        cls,
        rows: pd.DataFrame,
        query: list[Path],
        base: Path,
        keys: list[tuple[str, int, int]],
        mpu: NDArray[np.float64],
    ) -> SampleTable:
        tiles: dict[Path, int] = {}
        index = np.zeros((len(rows), 4), dtype=np.int64)
        for j, col in enumerate(_TILE_COLUMNS):
            for i, p in enumerate(rows[col].astype(str)):
                path = _resolve(base, p)
                index[i, j] = tiles.setdefault(path, len(tiles))
        if "sample_id" in rows.columns:
            ids = rows["sample_id"].astype(str).tolist()
        else:
            ids = [Path(str(p)).stem for p in rows["target_path"]]
        city = (
            rows["city_id"].astype(str).tolist() if "city_id" in rows.columns else ["?"] * len(rows)
        )
        return cls(
            sample_ids=ids,
            query_paths=query,
            tile_paths=list(tiles),
            tile_index=index,
            block_keys=keys,
            targets=rows[list(_LABELS)].to_numpy(np.float32),
            metres_per_unit=mpu,
            city_ids=city,
        )

    def subset(self, indices: Sequence[int] | NDArray[np.int64]) -> SampleTable:
        """The rows at ``indices`` (tiles re-indexed to those they use)."""
        idx = np.asarray(indices, dtype=np.int64)
        used, inverse = np.unique(self.tile_index[idx], return_inverse=True)
        return SampleTable(
            sample_ids=[self.sample_ids[i] for i in idx],
            query_paths=[self.query_paths[i] for i in idx],
            tile_paths=[self.tile_paths[i] for i in used],
            tile_index=inverse.reshape(-1, 4).astype(np.int64),
            block_keys=[self.block_keys[i] for i in idx],
            targets=self.targets[idx],
            metres_per_unit=self.metres_per_unit[idx],
            city_ids=[self.city_ids[i] for i in idx],
        )

    def even_subset(self, limit: int) -> SampleTable:
        """At most ``limit`` rows, evenly spaced (deterministic); all rows when ``limit`` is 0."""
        if limit <= 0 or limit >= len(self):
            return self
        return self.subset(np.unique(np.linspace(0, len(self) - 1, limit).round().astype(int)))


def _resolve(base: Path, text: str) -> Path:
    p = Path(text)
    return p if p.is_absolute() else base / p


def _reference_root(csv: Path, first: str) -> Path:
    """The folder relative paths of a reference table resolve from (tried: beside the CSV and
    up to two levels above it)."""
    if Path(first).is_absolute():
        return csv.parent
    for base in (csv.parent, csv.parent.parent, csv.parent.parent.parent):
        if (base / first).is_file():
            return base
    raise DatasetError(
        f"cannot find '{first}' from '{csv}'",
        "export with absolute paths, or give the export root (--path-root)",
    )


def load_many(paths: Sequence[Path], size: int, threads: int = 2) -> NDArray[np.uint8]:
    out = np.empty((len(paths), size, size, 3), dtype=np.uint8)

    def one(i: int) -> None:
        out[i] = load_rgb(paths[i], size)

    with ThreadPoolExecutor(max(1, threads)) as pool:
        list(pool.map(one, range(len(paths))))
    return out


#: One batch: images, targets and bookkeeping.
Batch = dict[str, Any]


class BearingDataset(Dataset[dict[str, Any]]):
    """A split as a torch Dataset (see the module docstring)."""

    def __init__(
        self, table: SampleTable, image_size: int, *, preload: bool = True, threads: int = 2
    ) -> None:
        self.table = table
        self.image_size = int(image_size)
        self._tiles = load_many(table.tile_paths, self.image_size, threads)
        self._queries = load_many(table.query_paths, self.image_size, threads) if preload else None

    def __len__(self) -> int:
        return len(self.table)

    def _query(self, i: int) -> NDArray[np.uint8]:
        if self._queries is not None:
            return np.asarray(self._queries[i])
        return load_rgb(self.table.query_paths[i], self.image_size)

    def __getitem__(self, i: int) -> dict[str, Any]:
        """Item ``i``: ``query`` (3, S, S), ``tiles`` (4, 3, S, S), ``position`` (2,),
        ``heading`` (2,), ``sample_id``."""
        t = self.table
        tiles = to_tensor(self._tiles[t.tile_index[i]])
        return {
            "query": to_tensor(self._query(i)[None])[0],
            "tiles": tiles,
            "position": torch.from_numpy(t.targets[i, :2].copy()),
            "heading": torch.from_numpy(t.targets[i, 2:].copy()),
            "sample_id": t.sample_ids[i],
        }

    def __getitems__(self, indices: Sequence[int]) -> Batch:
        """A whole batch, each distinct tile once: ``query`` (B, 3, S, S), ``tiles``
        (M, 3, S, S), ``tile_index`` (B, 4), ``position``, ``heading`` (B, 2), ``index``."""
        idx = np.asarray(indices, dtype=np.int64)
        used, inverse = np.unique(self.table.tile_index[idx], return_inverse=True)
        queries = (
            self._queries[idx]
            if self._queries is not None
            else np.stack([self._query(int(i)) for i in idx])
        )
        targets = torch.from_numpy(self.table.targets[idx].copy())
        return {
            "query": to_tensor(queries),
            "tiles": to_tensor(self._tiles[used]),
            "tile_index": torch.from_numpy(inverse.reshape(-1, 4).astype(np.int64)),
            "position": targets[:, :2],
            "heading": targets[:, 2:],
            "index": torch.from_numpy(idx),
        }


class BlockBatchSampler(Sampler[list[int]]):
    """Batches of ``batch_size`` samples, ``per_block`` from each of several random blocks.

    Every sample appears once per epoch; the order depends only on ``seed`` and the epoch.
    With ``per_block=1`` batches are plain random batches.
    """

    def __init__(
        self,
        block_keys: Sequence[tuple[str, int, int]],
        batch_size: int,
        per_block: int = 1,
        seed: int = 0,
        drop_last: bool = True,
    ) -> None:
        self.batch_size = batch_size
        self.per_block = max(1, per_block)
        self.seed = seed
        self.drop_last = drop_last
        self.epoch = 0
        groups: dict[tuple[str, int, int], list[int]] = {}
        for i, key in enumerate(block_keys):
            groups.setdefault(key, []).append(i)
        self.groups = list(groups.values())
        self.n = len(block_keys)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.n // self.batch_size if self.drop_last else math.ceil(self.n / self.batch_size)

    def __iter__(self) -> Iterator[list[int]]:
        rng = np.random.default_rng([self.seed, self.epoch])
        chunks: list[list[int]] = []
        for g in self.groups:
            order = rng.permutation(g).tolist()
            chunks += [order[k : k + self.per_block] for k in range(0, len(order), self.per_block)]
        flat = [i for c in (chunks[j] for j in rng.permutation(len(chunks))) for i in c]
        for k in range(0, len(flat), self.batch_size):
            batch = flat[k : k + self.batch_size]
            if len(batch) == self.batch_size or not self.drop_last:
                yield batch


#: New slot j takes the tile of old slot _ROT90_SLOTS[j] when the world turns 90 deg clockwise.
_ROT90_SLOTS = (2, 0, 3, 1)


def rotate_batch90(batch: Batch, k: int) -> Batch:
    """The batch with the world turned ``k`` x 90 degrees clockwise about each block centre.

    The query is what the camera sees, so it does not change; each tile is rotated and moves
    slot (p1 -> p2 -> p4 -> p3 -> p1), the position (x, y) becomes (-y, x) per turn and the
    heading gains 90 degrees (theta loses 90: (cos, sin) -> (sin, -cos)).
    """
    k %= 4
    if k == 0:
        return batch
    out = dict(batch)
    out["tiles"] = torch.rot90(batch["tiles"], -k, dims=(2, 3)).contiguous()
    index, pos, head = batch["tile_index"], batch["position"], batch["heading"]
    for _ in range(k):
        index = index[:, list(_ROT90_SLOTS)]
        pos = torch.stack([-pos[:, 1], pos[:, 0]], dim=1)
        head = torch.stack([head[:, 1], -head[:, 0]], dim=1)
    out["tile_index"], out["position"], out["heading"] = index, pos, head
    return out
