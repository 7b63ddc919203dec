"""The trained model as an evaluator :class:`~bearing_data.evaluation.Localizer`.

The ``bearing-uav`` localizer (``bearing-data navigate --localizer bearing-uav --param
run=RUN --param features=RUN/features.npz``). Tile vectors come from the feature table
(``bearing-data features``), so each step encodes only the query; a block whose tiles are not
in the table is encoded from the tiles the evaluator passes, once, and cached. The package's
``bearing_data.localizers`` entry point names :func:`bearing_uav_localizer`, which the
evaluator's registry loads only when the localizer is asked for (so without torch only this
localizer is missing, with an error naming the ``model`` extra). The evaluator calls
:meth:`ModelLocalizer.check_dataset` with the dataset it scores, which refuses a run trained on
another dataset or split (the dataset/split fingerprint).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from bearing_data.errors import ParameterError
from bearing_data.evaluation.localizer import BlockContext, ImageBGR, Prediction

from .checkpoints import check_run_dataset, load_run
from .data import bgr_to_input, to_tensor
from .features import FeatureTable, check_feature_table, encode_images

__all__ = ["ModelLocalizer", "bearing_uav_localizer", "block_tile_ids"]


def block_tile_ids(block: BlockContext) -> list[str]:
    """The ids of a block's tiles p1..p4, from its centre (tile ids ``{city}_rRR_cCC``)."""
    t = block.tile_size
    c0 = round(block.center[0] / t) - 1
    r0 = round(block.center[1] / t) - 1
    cells = ((r0, c0), (r0, c0 + 1), (r0 + 1, c0), (r0 + 1, c0 + 1))
    return [f"{block.city_id}_r{r:02d}_c{c:02d}" for r, c in cells]


class ModelLocalizer:
    """Bearing-UAV predictions for one query and block (or a batch of them)."""

    name = "bearing-uav"
    has_heading = True
    uses_images = True
    uses_truth = False

    def __init__(
        self,
        run: str | Path,
        features: str | Path | None = None,
        checkpoint: str = "best",
        device: str = "cpu",
        threads: int = 0,
        batch_size: int = 64,
    ) -> None:
        self.loaded = load_run(Path(run), checkpoint, device, threads or None)
        self.size = self.loaded.config.model.image_size
        self.batch_size = int(batch_size)
        self.table: FeatureTable | None = None
        if features:
            self.table = FeatureTable.load(Path(features))
            check_feature_table(self.table, self.loaded)
        self._cache: dict[str, NDArray[np.float32]] = {}

    def check_dataset(self, root: Path) -> None:
        """Refuse to localize on ``root`` when the run was trained on another dataset/split."""
        check_run_dataset(self.loaded, root)

    def _tile_vectors(self, block: BlockContext) -> NDArray[np.float32]:
        ids = block_tile_ids(block)
        if self.table is not None and all(t in self.table for t in ids):
            return self.table.lookup(ids)
        missing = [t for t in ids if t not in self._cache]
        if missing:
            if block.tiles is None:
                raise ValueError("the block has no tiles and they are not in the feature table")
            images = np.stack([bgr_to_input(img, self.size) for img in block.tiles])
            vecs = encode_images(self.loaded.model, images, 4, self.loaded.device)
            self._cache.update(zip(ids, vecs, strict=True))
        return np.stack([self._cache[t] for t in ids])

    @torch.no_grad()
    def predict_batch(
        self, queries: Sequence[ImageBGR], blocks: Sequence[BlockContext]
    ) -> list[Prediction]:
        """Predictions for pairs of query (BGR) and block, in order."""
        model, dev = self.loaded.model, self.loaded.device
        preds: list[Prediction] = []
        for k in range(0, len(queries), self.batch_size):
            qs, bs = queries[k : k + self.batch_size], blocks[k : k + self.batch_size]
            images = np.stack([bgr_to_input(q, self.size) for q in qs])
            u = model.encode(to_tensor(images).to(dev))
            tiles = torch.from_numpy(np.stack([self._tile_vectors(b) for b in bs])).to(dev)
            out = model.fuse(u, tiles)
            pos = out.position.float().cpu().numpy()
            head = out.heading.float().cpu().numpy()
            for (x, y), (c, s) in zip(pos, head, strict=True):
                ok = math.isfinite(float(c)) and math.hypot(float(c), float(s)) > 0
                preds.append(
                    Prediction(float(x), float(y), float(c) if ok else math.nan,
                               float(s) if ok else math.nan)
                )  # fmt: skip
        return preds

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        """The prediction for one query and its block."""
        return self.predict_batch([query_bgr], [block])[0]


def bearing_uav_localizer(**params: Any) -> ModelLocalizer:
    """Factory of the ``bearing-uav`` localizer: ``run=RUN`` (required), ``features=FILE``,
    ``checkpoint=best|last``, ``device=cpu``, ``threads=N``, ``batch_size=N``."""
    if "run" not in params:
        raise ParameterError(
            "the bearing-uav localizer needs its run folder", "pass --param run=RUN"
        )
    return ModelLocalizer(**params)
