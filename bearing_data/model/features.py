"""The tile feature table: every tile's GLUF vector, computed once (CONVENTIONS section 8).

A table is one ``.npz`` file: ``tile_id`` (the ids of ``tiles.csv``), ``vectors`` (float32,
``(N, K*D)``) and ``meta`` (JSON text: the checkpoint's sha256, the model's input size and
GLUF width, the dataset). With it, a localization or navigation step encodes only the query.
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from bearing_data import __version__, layout
from bearing_data.errors import DatasetError
from bearing_data.io.codecs import hash_file, write_atomic
from bearing_data.io.tables import read_table
from bearing_data.progress import NULL_PROGRESS, Progress

from .checkpoints import LoadedRun
from .data import load_rgb, to_tensor
from .network import BearingUAV

__all__ = ["FeatureTable", "check_feature_table", "compute_features", "encode_images"]


@dataclass
class FeatureTable:
    """Tile id -> GLUF vector."""

    tile_ids: list[str]
    vectors: NDArray[np.float32]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._row = {t: i for i, t in enumerate(self.tile_ids)}

    def __len__(self) -> int:
        return len(self.tile_ids)

    def __contains__(self, tile_id: object) -> bool:
        return tile_id in self._row

    def lookup(self, tile_ids: list[str]) -> NDArray[np.float32]:
        """Vectors of ``tile_ids`` in order, ``(len, K*D)``; a missing id is an error."""
        try:
            rows = [self._row[t] for t in tile_ids]
        except KeyError as exc:
            raise DatasetError(
                f"the feature table has no tile {exc}", "recompute it with 'bearing-data features'"
            ) from exc
        return self.vectors[rows]

    def save(self, path: Path) -> Path:
        """Write the table (``.npz``) atomically."""
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez(
            buf,
            tile_id=np.array(self.tile_ids, dtype=str),
            vectors=self.vectors.astype(np.float32),
            meta=np.array(json.dumps(self.meta)),
        )
        write_atomic(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: Path) -> FeatureTable:
        """Read a table written by :meth:`save`."""
        if not path.is_file():
            raise DatasetError(
                f"feature table '{path}' is missing", "make it with 'bearing-data features'"
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                ids = [str(t) for t in data["tile_id"]]
                vectors = np.asarray(data["vectors"], dtype=np.float32)
                meta = json.loads(str(data["meta"]))
        except (OSError, KeyError, ValueError) as exc:
            raise DatasetError(f"cannot read feature table '{path}': {exc}") from exc
        return cls(ids, vectors, meta)


@torch.no_grad()
def encode_images(
    model: BearingUAV, images: NDArray[np.uint8], batch_size: int, device: torch.device
) -> NDArray[np.float32]:
    """GLUF vectors of RGB uint8 images ``(N, S, S, 3)`` (model in eval mode)."""
    model.eval()
    out = []
    for k in range(0, len(images), batch_size):
        batch = to_tensor(images[k : k + batch_size]).to(device)
        out.append(model.encode(batch).float().cpu().numpy())
    width = model.config.gluf_dim
    return np.concatenate(out) if out else np.zeros((0, width), np.float32)


def compute_features(
    model: BearingUAV,
    dataset: Path,
    *,
    checkpoint: Path | None = None,
    batch_size: int = 64,
    device: torch.device | None = None,
    progress: Progress = NULL_PROGRESS,
) -> FeatureTable:
    """GLUF vectors of every tile in ``dataset``'s ``tiles.csv``."""
    device = device or torch.device("cpu")
    tiles = read_table(dataset / layout.TILES_TABLE)
    if tiles.empty:
        raise DatasetError(f"'{dataset}' has no tiles", "run 'bearing-data tile' first")
    size = model.config.image_size
    ids = tiles["tile_id"].astype(str).tolist()
    paths = [dataset / str(p) for p in tiles["path"]]
    t0 = time.perf_counter()
    progress.start("features", len(paths))
    vectors = []
    chunk = max(batch_size, 1) * 4
    for k in range(0, len(paths), chunk):
        images = np.stack([load_rgb(p, size) for p in paths[k : k + chunk]])
        vectors.append(encode_images(model, images, batch_size, device))
        progress.advance(len(images))
    meta = {
        "format": "bearing-uav-features/1",
        "bearing_data_version": __version__,
        "dataset": str(dataset),
        "checkpoint": str(checkpoint) if checkpoint else None,
        "checkpoint_sha256": hash_file(checkpoint) if checkpoint else None,
        "image_size": size,
        "gluf_dim": model.config.gluf_dim,
        "tiles": len(ids),
        "seconds": time.perf_counter() - t0,
    }
    return FeatureTable(ids, np.concatenate(vectors), meta)


def check_feature_table(features: FeatureTable, loaded: LoadedRun) -> None:
    """Refuse a feature table made by another checkpoint or for another input size."""
    sha = features.meta.get("checkpoint_sha256")
    if sha and sha != hash_file(loaded.checkpoint):
        raise DatasetError(
            "the feature table was computed with another checkpoint",
            "recompute it with 'bearing-data features RUN DATASET'",
        )
    if (
        int(features.meta.get("gluf_dim", loaded.config.model.gluf_dim))
        != loaded.config.model.gluf_dim
    ):
        raise DatasetError("the feature table's vector width differs from the model's")
