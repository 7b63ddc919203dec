"""How much a split leaks: footprint overlap and shared tiles between its parts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from bearing_data.geometry import overlaps_any
from bearing_data.splits.options import LEAKAGE_PAIRS
from bearing_data.splits.poses import TILE_COLUMNS, check_columns, footprints

__all__ = ["LEAKAGE_DEFINITIONS", "leakage_report"]

#: What the leakage report counts, written beside it in splits/leakage.json.
LEAKAGE_DEFINITIONS = {
    "footprint_overlap": "query samples whose rotated patch footprint overlaps, with positive "
    "area, the footprint of any reference sample of the same city",
    "shared_tile": "query samples with one of their tiles p1..p4 among the tiles of the "
    "reference samples' blocks",
    "excluded": "region buffer samples, in no split and in no pair",
    "cost": "samples in no split (region buffers): count and share of all samples; the price "
    "of the buffers that keep every pair of splits apart",
}


def leakage_report(table: pd.DataFrame, split: pd.Series) -> dict[str, dict[str, Any]]:
    """Footprint overlap and shared tiles of val/test samples with train (and test with val).

    Keys ``{query}_vs_{ref}`` for :data:`LEAKAGE_PAIRS`; each gives the query split's sample
    count, how many of them overlap any reference footprint (``footprint_overlap``) and how
    many use a tile of a reference sample's block (``shared_tile``), with their shares (None
    when the query split is empty). ``excluded`` samples take part in no pair.
    """
    check_columns(table, TILE_COLUMNS)
    fp = footprints(table)
    labels = split.reindex(table.index).to_numpy()
    tiles = pd.factorize(np.concatenate([table[c].astype(str).to_numpy() for c in TILE_COLUMNS]))
    tile_codes = tiles[0].reshape(len(TILE_COLUMNS), -1).T
    out: dict[str, dict[str, Any]] = {}
    for q, r in LEAKAGE_PAIRS:
        qm, rm = labels == q, labels == r
        overlap = overlaps_any(fp.take(qm), fp.take(rm))
        ref_tiles = np.zeros(len(tiles[1]), dtype=bool)
        ref_tiles[tile_codes[rm].ravel()] = True
        shared = ref_tiles[tile_codes[qm]].any(axis=1)
        n = int(qm.sum())
        out[f"{q}_vs_{r}"] = {
            "samples": n,
            "footprint_overlap": int(overlap.sum()),
            "footprint_overlap_share": float(overlap.mean()) if n else None,
            "shared_tile": int(shared.sum()),
            "shared_tile_share": float(shared.mean()) if n else None,
        }
    return out
