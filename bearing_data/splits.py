"""Train/val/test splits of a dataset, and a report of how much they leak.

Strategies (each returns one label per sample: ``train``, ``val``, ``test`` or ``excluded``):

- ``random``: samples shuffled and cut at the ratios (the paper's 7:2:1). Neighbouring samples
  of one block land in different splits, so nearly every test view overlaps a training view.
- ``block``: whole blocks shuffled and assigned. No block is split, but neighbouring blocks
  share tiles and their views overlap, which the leakage report shows.
- ``region``: square cells of ``cell`` x ``cell`` blocks (per city) held out whole for test or
  val; every training block within ``buffer`` blocks (Chebyshev distance, in block indices) of
  a held-out block is relabelled ``excluded`` (used by no split), and the ratios are met among
  the kept samples (train + val + test). The default buffer is the smallest that makes
  footprint overlap and shared tiles with train impossible, from the grid geometry
  (:func:`required_buffer`): 2 blocks at the default 256 px tiles and patches.
- ``city``: leave one city out for test (``test_city``); val is a second city (``val_city``) or
  whole blocks drawn from the remaining cities at the val share of the ratios.

Blocks and cells are pooled over all cities and shuffled with one generator; blocks are cut in
that order (test first, then val, each the prefix whose sample count is closest to its share,
at least one block when its share is above zero, the rest train), cells are assigned one by one
(:func:`assign_regions`). All randomness comes from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(stream,)))`` with ``stream`` derived
from the strategy name (:data:`SEED_DERIVATION`).

Leakage, for the pairs val/train, test/train and test/val: the share of the first split's
samples whose patch footprint (the rotated square of ``patch_size`` about (u, v), as
:func:`bearing_data.geometry.patch_corners`) overlaps with positive area the footprint of any
sample of the second split in the same city, and the share with one of its tiles p1..p4 among
the tiles of the second split's blocks. :func:`split_dataset` writes the ``split`` column into
``metadata.csv``, ``splits/{train,val,test}.csv``, ``splits/leakage.json`` and the manifest's
``split`` section.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.manifest import read_manifest, update_manifest
from bearing_data.metadata import table_to_csv
from bearing_data.output import staged
from bearing_data.seeds import split_rng

__all__ = [
    "DEFAULT_CELL",
    "DEFAULT_RATIOS",
    "EXCLUDED",
    "LEAKAGE_PAIRS",
    "SEED_DERIVATION",
    "SPLITS",
    "SPLIT_COLUMN",
    "SPLIT_VALUES",
    "STRATEGIES",
    "Footprints",
    "Ratios",
    "SplitReport",
    "assign_blocks",
    "assign_cities",
    "assign_random",
    "assign_regions",
    "check_ratios",
    "leakage_report",
    "overlaps_any",
    "parse_ratios",
    "pose_table",
    "required_buffer",
    "split_dataset",
    "squares_overlap",
]

SPLITS: tuple[str, str, str] = ("train", "val", "test")
EXCLUDED = "excluded"
#: Values of the ``split`` column of metadata.csv.
SPLIT_VALUES: tuple[str, ...] = (*SPLITS, EXCLUDED)
SPLIT_COLUMN = "split"
STRATEGIES: tuple[str, ...] = ("random", "block", "region", "city")
DEFAULT_RATIOS: tuple[float, float, float] = (0.7, 0.2, 0.1)
DEFAULT_CELL = 2
SPLITS_DIR = "splits"
LEAKAGE_JSON = f"{SPLITS_DIR}/leakage.json"
#: (query split, reference split) pairs of the leakage report.
LEAKAGE_PAIRS: tuple[tuple[str, str], ...] = (("val", "train"), ("test", "train"), ("test", "val"))
SEED_DERIVATION = (
    "numpy.random.default_rng(numpy.random.SeedSequence(seed, spawn_key=(stream,))) with "
    "stream = first 4 bytes (little-endian) of sha256('split:' + strategy)"
)
#: What the leakage report counts, written beside it in splits/leakage.json.
LEAKAGE_DEFINITIONS = {
    "footprint_overlap": "query samples whose rotated patch footprint overlaps, with positive "
    "area, the footprint of any reference sample of the same city",
    "shared_tile": "query samples with one of their tiles p1..p4 among the tiles of the "
    "reference samples' blocks",
    "excluded": "region buffer samples, in no split and in no pair",
}
#: Penetration (px) below which two footprints count as touching, not overlapping.
OVERLAP_EPS = 1e-6

_TRAIN, _VAL, _TEST, _EXCLUDED = 0, 1, 2, 3
_LABELS = np.array(SPLIT_VALUES, dtype=object)
_TILE_COLUMNS = ("p1_path", "p2_path", "p3_path", "p4_path")
_POSE_COLUMNS = ("city_id", "block_x", "block_y", "u", "v", "heading_deg", "patch_size")

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Ratios(NamedTuple):
    """Shares of the samples for train, val and test (non-negative, summing to 1)."""

    train: float
    val: float
    test: float

    def text(self) -> str:
        return ",".join(f"{r:g}" for r in self)


# ------------------------------------------------------------------------------ parameters
def parse_ratios(text: str) -> Ratios:
    """``"0.7,0.2,0.1"`` as :class:`Ratios` (checked by :func:`check_ratios`)."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ParameterError(
            f"--ratios '{text}' is not three numbers train,val,test", "write it like 0.7,0.2,0.1"
        )
    return check_ratios(values)


def check_ratios(ratios: Sequence[float], strategy: str | None = None) -> Ratios:
    """Three finite non-negative shares summing to 1, train above 0, and test above 0 for the
    strategies that cut a test set by ratio (random, block, region; not city, nor None)."""
    if len(ratios) != 3:
        raise ParameterError(
            f"ratios {list(ratios)} are not three shares", "give train,val,test like 0.7,0.2,0.1"
        )
    r = Ratios(*(float(x) for x in ratios))
    text = r.text()
    if not all(math.isfinite(x) and x >= 0 for x in r):
        raise ParameterError(
            f"--ratios {text} has a negative or non-finite share",
            "give three shares of at least 0 that sum to 1",
        )
    if abs(sum(r) - 1.0) > 1e-6:
        raise ParameterError(
            f"--ratios {text} sum to {sum(r):g}, not 1", "give three shares that sum to 1"
        )
    if r.train <= 0:
        raise ParameterError(f"--ratios {text} gives train no share", "give train a share above 0")
    if strategy not in (None, "city") and r.test <= 0:
        raise ParameterError(
            f"--ratios {text} gives test no share, which --strategy {strategy} needs",
            "give test a share above 0",
        )
    return r


def required_buffer(
    tile_size: int = 256,
    stride_tiles: int = 1,
    sampling_half: float | None = None,
    patch_size: float = 256,
) -> int:
    """Smallest buffer (in blocks) that rules out footprint overlap and shared tiles with train.

    Pose centres of a block lie within ``sampling_half`` (default ``tile_size / 2``) of its
    centre, and block centres are ``tile_size * stride_tiles`` apart, so the sampling areas of
    blocks ``k`` apart are separated by ``g(k) = k * tile_size * stride_tiles - 2 * half``
    along an axis. A footprint reaches its half-diagonal ``patch_size / sqrt(2)`` (181 px for
    256 px) from its centre, so two footprints can overlap only when ``g(k)`` is less than
    twice that (362 px). At the defaults ``g(1) = 0`` and ``g(2) = 256 px < 362 px``: two
    footprints 45 degrees rotated, one block apart across a one-block gap, still overlap, so a
    1-block buffer is not enough. ``g(3) = 512 px`` is, so the buffer is 2. Blocks share a tile
    when ``k * stride_tiles < 2``, which a buffer of 1 already rules out at stride 1.
    """
    step = tile_size * stride_tiles
    half = tile_size / 2 if sampling_half is None else sampling_half
    reach = 2 * patch_size / math.sqrt(2) + 2 * half
    k_footprint = math.ceil(reach / step - 1e-9)
    k_tiles = math.ceil(2 / stride_tiles)
    return max(k_footprint, k_tiles, 1) - 1


# ------------------------------------------------------------------------------ assignment
def _cut_units(weights: IntArray, ratios: Ratios, rng: np.random.Generator) -> IntArray:
    """Split codes of blocks of the given sample counts: shuffle, then cut test, then val, as
    the prefixes whose counts are closest to their shares; the rest train."""
    n = len(weights)
    needed = sum(r > 0 for r in ratios)
    if n < needed:
        raise ParameterError(
            f"{n} block(s) cannot be shared out at ratios {ratios.text()}: every split with a "
            "share needs at least one block",
            "use fewer non-zero shares, or a dataset with more blocks",
        )
    order = rng.permutation(n)
    w = weights[order].astype(np.float64)
    total = float(w.sum())
    codes = np.full(n, _TRAIN, dtype=np.int64)
    start = 0
    for code, share in ((_TEST, ratios.test), (_VAL, ratios.val)):
        if share <= 0:
            continue
        later = (1 if code == _TEST and ratios.val > 0 else 0) + 1  # train always has a share
        cum = np.cumsum(w[start : n - later])
        k = 1 + int(np.argmin(np.abs(cum - share * total)))
        codes[order[start : start + k]] = code
        start += k
    return codes


def _labels(codes: IntArray, index: pd.Index) -> pd.Series:
    return pd.Series(_LABELS[codes], index=index, name=SPLIT_COLUMN, dtype=object)


def _check_columns(table: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise DatasetError(
            f"metadata has no column(s) {', '.join(missing)}", "rebuild it with bearing-data build"
        )


def assign_random(table: pd.DataFrame, ratios: Ratios, rng: np.random.Generator) -> pd.Series:
    """Samples shuffled and cut at the ratios (counts by largest remainder)."""
    n = len(table)
    exact = np.array([ratios.test, ratios.val, ratios.train]) * n
    counts = np.floor(exact).astype(np.int64)
    for i in np.argsort(-(exact - counts), kind="stable")[: n - int(counts.sum())]:
        counts[i] += 1
    if any(
        c == 0 and r > 0
        for c, r in zip(counts, (ratios.test, ratios.val, ratios.train), strict=True)
    ):
        raise ParameterError(
            f"{n} sample(s) cannot be shared out at ratios {ratios.text()}",
            "use a dataset with more samples",
        )
    order = rng.permutation(n)
    codes = np.full(n, _TRAIN, dtype=np.int64)
    codes[order[: counts[0]]] = _TEST
    codes[order[counts[0] : counts[0] + counts[1]]] = _VAL
    return _labels(codes, table.index)


def _group_codes(table: pd.DataFrame, keys: list[str]) -> tuple[IntArray, IntArray]:
    """Per-row group number (groups in sorted key order) and each group's size."""
    gid = np.asarray(table.groupby(keys, sort=True).ngroup(), dtype=np.int64)
    return gid, np.asarray(np.bincount(gid), dtype=np.int64)


def assign_blocks(table: pd.DataFrame, ratios: Ratios, rng: np.random.Generator) -> pd.Series:
    """Whole blocks (``city_id, block_x, block_y``) shuffled and assigned."""
    _check_columns(table, ("city_id", "block_x", "block_y"))
    gid, sizes = _group_codes(table, ["city_id", "block_y", "block_x"])
    return _labels(_cut_units(sizes, ratios, rng)[gid], table.index)


class _CityGrid:
    """Per-city block grids of sample counts and split codes, with running totals."""

    def __init__(self, city: IntArray, bx: IntArray, by: IntArray) -> None:
        self.weight: list[IntArray] = []
        self.code: list[IntArray] = []
        for c in range(int(city.max()) + 1):
            rows = city == c
            w = np.zeros((int(by[rows].max()) + 1, int(bx[rows].max()) + 1), dtype=np.int64)
            np.add.at(w, (by[rows], bx[rows]), 1)
            self.weight.append(w)
            self.code.append(np.full(w.shape, _TRAIN, dtype=np.int64))
        self.totals = np.zeros(4, dtype=np.int64)
        self.totals[_TRAIN] = len(city)

    def holding(
        self, c: int, cell: tuple[slice, slice], ring: tuple[slice, slice], split: int
    ) -> tuple[IntArray, BoolArray]:
        """Totals after holding ``cell`` out as ``split``, and the train blocks it excludes."""
        w, code = self.weight[c], self.code[c]
        inside = np.zeros(w.shape, dtype=bool)
        inside[cell] = True
        newly = np.zeros(w.shape, dtype=bool)
        newly[ring] = True
        newly &= ~inside & (code == _TRAIN)
        w_train = int(w[inside & (code == _TRAIN)].sum())
        w_excl = int(w[inside & (code == _EXCLUDED)].sum())
        w_new = int(w[newly].sum())
        after = self.totals.copy()
        after[_TRAIN] -= w_train + w_new
        after[_EXCLUDED] += w_new - w_excl
        after[split] += w_train + w_excl
        return after, newly

    def hold(self, c: int, cell: tuple[slice, slice], newly: BoolArray, split: int) -> None:
        self.code[c][cell] = split
        self.code[c][newly] = _EXCLUDED


def _share_error(totals: IntArray, target: FloatArray) -> float:
    """Squared distance of the kept samples' train/val/test shares from the ratios."""
    kept = totals[[_TRAIN, _VAL, _TEST]].astype(np.float64)
    return float(((kept / max(kept.sum(), 1.0) - target) ** 2).sum())


def assign_regions(
    table: pd.DataFrame,
    ratios: Ratios,
    rng: np.random.Generator,
    cell: int = DEFAULT_CELL,
    buffer: int = 2,
) -> pd.Series:
    """Cells of ``cell`` x ``cell`` blocks per city held out whole for test, then val; train
    blocks within ``buffer`` blocks of a held-out cell become ``excluded``.

    Cells are visited in a seeded shuffled order: the first goes to test, the next to val, and
    each later one to the split (test, val, or train by default) that brings the shares of the
    kept samples (train + val + test: the ratios hold among the samples a model uses) closest
    to the ratios, counting the train samples its buffer would exclude. Train cells lose their
    blocks within the buffer of held-out cells.
    """
    if cell < 1 or buffer < 0:
        raise ParameterError(
            f"--cell {cell} / --buffer {buffer}: cell must be at least 1 and buffer at least 0"
        )
    _check_columns(table, ("city_id", "block_x", "block_y"))
    bx = table["block_x"].to_numpy(dtype=np.int64)
    by = table["block_y"].to_numpy(dtype=np.int64)
    city = np.asarray(pd.factorize(table["city_id"].astype(str), sort=True)[0], dtype=np.int64)
    units = np.unique(np.stack([city, by // cell, bx // cell], axis=1), axis=0)
    needed = sum(r > 0 for r in ratios)
    if len(units) < needed:
        raise ParameterError(
            f"{len(units)} cell(s) of {cell}x{cell} blocks cannot be shared out at ratios "
            f"{ratios.text()}: every split with a share needs at least one cell",
            "use a smaller --cell, or a dataset with more blocks",
        )
    grid = _CityGrid(city, bx, by)
    target = np.array([ratios.train, ratios.val, ratios.test])
    held = [k for k, r in ((_TEST, ratios.test), (_VAL, ratios.val)) if r > 0]
    for pos, unit in enumerate(rng.permutation(len(units))):
        c, cy, cx = (int(x) for x in units[unit])
        inner = (slice(cy * cell, cy * cell + cell), slice(cx * cell, cx * cell + cell))
        ring = (
            slice(max(cy * cell - buffer, 0), cy * cell + cell + buffer),
            slice(max(cx * cell - buffer, 0), cx * cell + cell + buffer),
        )
        options = [(split, *grid.holding(c, inner, ring, split)) for split in held]
        if pos < len(held):  # the first cells go to test, then val: each gets one
            choice = options[pos]
        else:
            choice = min(options, key=lambda o: _share_error(o[1], target))
            if _share_error(choice[1], target) >= _share_error(grid.totals, target):
                continue  # the cell stays train
        grid.hold(c, inner, choice[2], choice[0])
        grid.totals = choice[1]
    codes = np.concatenate([g.ravel() for g in grid.code])
    offsets = np.cumsum([0] + [g.size for g in grid.code])[:-1]
    widths = np.array([g.shape[1] for g in grid.code])
    sample_codes = codes[offsets[city] + by * widths[city] + bx]
    if not (sample_codes == _TRAIN).any():
        raise ParameterError(
            f"--cell {cell} with --buffer {buffer} leaves no train samples (every train block "
            "is within the buffer of a val or test cell)",
            "use a smaller --cell or --buffer, another --seed, or a dataset with more blocks",
        )
    return _labels(sample_codes, table.index)


def assign_cities(
    table: pd.DataFrame,
    ratios: Ratios,
    rng: np.random.Generator,
    test_city: str,
    val_city: str | None = None,
) -> pd.Series:
    """Leave ``test_city`` out for test; val is ``val_city`` or whole blocks of the other
    cities drawn at the val share of train + val."""
    _check_columns(table, ("city_id", "block_x", "block_y"))
    city = table["city_id"].astype(str)
    ids = sorted(city.unique())
    if len(ids) < 2:
        raise ParameterError(
            f"a city split needs at least two cities; the dataset has one ({', '.join(ids)})",
            "use --strategy region or block, or add a city with bearing-data tile and sample",
        )
    for name, cid in (("--test-city", test_city), ("--val-city", val_city)):
        if cid is not None and cid not in ids:
            raise ParameterError(
                f"{name} '{cid}' is not a city of the dataset", f"choose from {', '.join(ids)}"
            )
    if val_city == test_city:
        raise ParameterError(
            f"--val-city and --test-city are both '{test_city}'", "choose two different cities"
        )
    codes = np.full(len(table), _TRAIN, dtype=np.int64)
    codes[(city == test_city).to_numpy()] = _TEST
    if val_city is not None:
        if len(ids) < 3:
            raise ParameterError(
                f"--test-city {test_city} and --val-city {val_city} leave no city for train",
                "drop --val-city (val is then drawn from the other cities' blocks)",
            )
        codes[(city == val_city).to_numpy()] = _VAL
    elif ratios.val > 0:
        rest = (city != test_city).to_numpy()
        sub = table.loc[rest]
        share = ratios.val / (ratios.train + ratios.val)
        sub_codes = assign_blocks(sub, Ratios(1 - share, share, 0.0), rng)
        codes[np.flatnonzero(rest)[(sub_codes == "val").to_numpy()]] = _VAL
    return _labels(codes, table.index)


# ------------------------------------------------------------------------------ footprints
@dataclass(frozen=True)
class Footprints:
    """Rotated square footprints: city code, centre (u, v), cos/sin of heading, half-size."""

    city: IntArray
    u: FloatArray
    v: FloatArray
    cos: FloatArray
    sin: FloatArray
    half: FloatArray

    @classmethod
    def from_arrays(
        cls,
        u: Sequence[float] | FloatArray,
        v: Sequence[float] | FloatArray,
        heading_deg: Sequence[float] | FloatArray,
        size: Sequence[float] | FloatArray | float,
        city: Sequence[int] | IntArray | None = None,
    ) -> Footprints:
        """Footprints of patches of side ``size`` at (u, v) with compass headings."""
        uu = np.asarray(u, dtype=np.float64)
        h = np.deg2rad(np.asarray(heading_deg, dtype=np.float64))
        return cls(
            city=np.zeros(len(uu), np.int64) if city is None else np.asarray(city, np.int64),
            u=uu,
            v=np.asarray(v, dtype=np.float64),
            cos=np.cos(h),
            sin=np.sin(h),
            half=np.broadcast_to(np.asarray(size, dtype=np.float64) / 2, uu.shape).copy(),
        )

    def __len__(self) -> int:
        return len(self.u)

    def take(self, idx: IntArray | BoolArray) -> Footprints:
        return Footprints(
            self.city[idx], self.u[idx], self.v[idx], self.cos[idx], self.sin[idx], self.half[idx]
        )


def _pair_overlap(a: Footprints, ia: IntArray, b: Footprints, ib: IntArray) -> BoolArray:
    """Whether footprints ``a[ia]`` and ``b[ib]`` overlap with positive area, pairwise.

    Inscribed circles that intersect accept, bounding circles that do not reject; the rest get
    the separating-axis test on the four edge normals. Projected on a square's own axes, the
    other square of half-size h at relative angle d spans ``h * (|cos d| + |sin d|)``.
    """
    dx = b.u[ib] - a.u[ia]
    dy = b.v[ib] - a.v[ia]
    ha, hb = a.half[ia], b.half[ib]
    d2 = dx * dx + dy * dy
    hit = d2 < (ha + hb - OVERLAP_EPS) ** 2
    maybe = np.flatnonzero(~hit & (d2 < 2.0 * (ha + hb) ** 2))
    if len(maybe):
        dx, dy, ha, hb = dx[maybe], dy[maybe], ha[maybe], hb[maybe]
        ca, sa = a.cos[ia[maybe]], a.sin[ia[maybe]]
        cb, sb = b.cos[ib[maybe]], b.sin[ib[maybe]]
        k = np.abs(ca * cb + sa * sb) + np.abs(sa * cb - ca * sb)
        lim_a = ha + hb * k - OVERLAP_EPS
        lim_b = hb + ha * k - OVERLAP_EPS
        hit[maybe] = (
            (np.abs(dx * ca + dy * sa) < lim_a)
            & (np.abs(dy * ca - dx * sa) < lim_a)
            & (np.abs(dx * cb + dy * sb) < lim_b)
            & (np.abs(dy * cb - dx * sb) < lim_b)
        )
    return hit


def squares_overlap(a: Footprints, b: Footprints) -> BoolArray:
    """Element-wise: does footprint ``a[i]`` overlap ``b[i]`` with positive area?"""
    idx = np.arange(len(a), dtype=np.int64)
    return _pair_overlap(a, idx, b, idx)


_KEY_OFF = 1 << 20


def _cell_key(city: IntArray, gx: IntArray, gy: IntArray) -> IntArray:
    return np.asarray((city << 42) | ((gx + _KEY_OFF) << 21) | (gy + _KEY_OFF), dtype=np.int64)


def overlaps_any(query: Footprints, ref: Footprints, chunk: int = 2048) -> BoolArray:
    """For each query footprint: does it overlap any reference footprint of the same city?

    Reference centres are bucketed on a grid of cells as wide as the largest possible reach
    (the sum of two half-diagonals), so only the 3 x 3 cells around a query can hold a match;
    candidate pairs are tested in vectorised chunks, the query's own cell first, and a query
    that already has a match is not tested again.
    """
    hit = np.zeros(len(query), dtype=bool)
    if not len(query) or not len(ref):
        return hit
    width = 2.0 * math.sqrt(2.0) * float(max(query.half.max(), ref.half.max())) + 1e-6
    rkey = _cell_key(
        ref.city, np.floor(ref.u / width).astype(np.int64), np.floor(ref.v / width).astype(np.int64)
    )
    order = np.argsort(rkey, kind="stable").astype(np.int64)
    skeys = rkey[order]
    qgx = np.floor(query.u / width).astype(np.int64)
    qgy = np.floor(query.v / width).astype(np.int64)
    offsets = [(0, 0)] + [(x, y) for y in (-1, 0, 1) for x in (-1, 0, 1) if (x, y) != (0, 0)]
    for start in range(0, len(query), chunk):
        idx = np.arange(start, min(start + chunk, len(query)), dtype=np.int64)
        for ox, oy in offsets:
            idx = idx[~hit[idx]]
            if not len(idx):
                break
            keys = _cell_key(query.city[idx], qgx[idx] + ox, qgy[idx] + oy)
            lo = np.searchsorted(skeys, keys, "left")
            n = np.searchsorted(skeys, keys, "right") - lo
            total = int(n.sum())
            if not total:
                continue
            qi = np.repeat(idx, n)
            first = np.repeat(lo - (np.cumsum(n) - n), n)
            ri = order[first + np.arange(total)]
            ok = _pair_overlap(query, qi, ref, ri)
            hit[qi[ok]] = True
    return hit


# ------------------------------------------------------------------------------ leakage
def _footprints(table: pd.DataFrame) -> Footprints:
    _check_columns(table, _POSE_COLUMNS)
    city = pd.factorize(table["city_id"].astype(str), sort=True)[0]
    return Footprints.from_arrays(
        table["u"].to_numpy(np.float64),
        table["v"].to_numpy(np.float64),
        table["heading_deg"].to_numpy(np.float64),
        table["patch_size"].to_numpy(np.float64),
        city.astype(np.int64),
    )


def leakage_report(table: pd.DataFrame, split: pd.Series) -> dict[str, dict[str, Any]]:
    """Footprint overlap and shared tiles of val/test samples with train (and test with val).

    Keys ``{query}_vs_{ref}`` for :data:`LEAKAGE_PAIRS`; each gives the query split's sample
    count, how many of them overlap any reference footprint (``footprint_overlap``) and how
    many use a tile of a reference sample's block (``shared_tile``), with their shares (None
    when the query split is empty). ``excluded`` samples take part in no pair.
    """
    _check_columns(table, _TILE_COLUMNS)
    fp = _footprints(table)
    labels = split.reindex(table.index).to_numpy()
    tiles = pd.factorize(np.concatenate([table[c].astype(str).to_numpy() for c in _TILE_COLUMNS]))
    tile_codes = tiles[0].reshape(len(_TILE_COLUMNS), -1).T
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


# ------------------------------------------------------------------------------ the command
@dataclass
class SplitReport:
    """What :func:`split_dataset` did."""

    root: Path
    strategy: str
    seed: int
    ratios: Ratios | None
    cell: int | None
    buffer: int | None
    buffer_required: int | None
    test_city: str | None
    val_city: str | None
    counts: dict[str, int]
    blocks: dict[str, int]
    leakage: dict[str, dict[str, Any]]
    seconds: float = 0.0

    def section(self) -> dict[str, Any]:
        """The manifest's ``split`` section."""
        return {
            "strategy": self.strategy,
            "seed": self.seed,
            "seed_derivation": SEED_DERIVATION,
            "ratios": None if self.ratios is None else list(self.ratios),
            "cell": self.cell,
            "buffer": self.buffer,
            "buffer_required": self.buffer_required,
            "test_city": self.test_city,
            "val_city": self.val_city,
            "column": SPLIT_COLUMN,
            "values": list(SPLIT_VALUES),
            "counts": self.counts,
            "blocks": self.blocks,
            "leakage": self.leakage,
        }


def pose_table(raw: pd.DataFrame) -> pd.DataFrame:
    """The columns the splitter reads, typed, from ``metadata.csv`` read as text."""
    _check_columns(raw, (*_POSE_COLUMNS, *_TILE_COLUMNS))
    try:
        return pd.DataFrame(
            {
                "city_id": raw["city_id"],
                "block_x": raw["block_x"].astype(np.int64),
                "block_y": raw["block_y"].astype(np.int64),
                "u": raw["u"].astype(np.float64),
                "v": raw["v"].astype(np.float64),
                "heading_deg": raw["heading_deg"].astype(np.float64),
                "patch_size": raw["patch_size"].astype(np.float64),
                **{c: raw[c] for c in _TILE_COLUMNS},
            }
        )
    except ValueError as exc:
        raise DatasetError(
            f"metadata.csv has a malformed pose value ({exc})",
            "rebuild the dataset or run bearing-data validate",
        ) from None


def _dataset_buffer(manifest: dict[str, Any], poses: pd.DataFrame) -> int:
    grid = manifest.get("recipe", {}).get("grid", {})
    return required_buffer(
        int(grid.get("tile_size", 256)),
        int(grid.get("stride_tiles", 1)),
        grid.get("sampling_half"),
        float(poses["patch_size"].max()),
    )


def split_dataset(
    root: Path,
    *,
    strategy: str = "random",
    ratios: Sequence[float] | None = None,
    seed: int | None = None,
    cell: int | None = None,
    buffer: int | None = None,
    test_city: str | None = None,
    val_city: str | None = None,
) -> SplitReport:
    """Split a dataset's samples and write the ``split`` column, ``splits/`` and the manifest.

    ``seed`` defaults to the manifest's root seed; ``ratios`` to 0.7, 0.2, 0.1; ``cell`` (region
    only) to 2 blocks; ``buffer`` (region only) to :func:`required_buffer` of the dataset's grid.
    Re-running replaces the previous split.
    """
    t0 = time.perf_counter()
    if strategy not in STRATEGIES:
        raise ParameterError(
            f"--strategy '{strategy}' is unknown", f"choose one of {', '.join(STRATEGIES)}"
        )
    for name, value, allowed in (
        ("--cell", cell, "region"),
        ("--buffer", buffer, "region"),
        ("--test-city", test_city, "city"),
        ("--val-city", val_city, "city"),
    ):
        if value is not None and strategy != allowed:
            raise ParameterError(
                f"{name} applies only to --strategy {allowed}",
                f"drop {name} or use --strategy {allowed}",
            )
    if strategy == "city" and test_city is None:
        raise ParameterError("--strategy city needs --test-city", "name the city to hold out")
    if cell is not None and cell < 1:
        raise ParameterError(f"--cell is {cell}", "give a cell size of at least 1 block")
    if buffer is not None and buffer < 0:
        raise ParameterError(f"--buffer is {buffer}", "give a buffer of at least 0 blocks")
    if seed is not None and seed < 0:
        raise ParameterError(f"--seed is {seed}", "give a non-negative whole number")
    r = check_ratios(DEFAULT_RATIOS if ratios is None else ratios, strategy)
    if not (root / layout.MANIFEST).is_file():
        raise DatasetError(
            f"'{root}' is not a bearing-data dataset (no manifest.json)",
            "build one with bearing-data build",
        )
    manifest = read_manifest(root)
    if seed is None:
        seed = manifest.get("seeds", {}).get("root_seed", manifest.get("recipe", {}).get("seed"))
        if not isinstance(seed, int):
            raise DatasetError("the manifest records no root seed", "pass --seed")
    path = root / layout.METADATA
    if not path.is_file():
        raise DatasetError(f"'{path}' is missing", "sample the dataset first (bearing-data build)")
    raw = pd.read_csv(path, dtype=str, keep_default_na=False)
    if not len(raw):
        raise DatasetError(f"'{path}' has no samples", "sample the dataset first")
    raw = raw.drop(columns=[SPLIT_COLUMN], errors="ignore")
    poses = pose_table(raw)
    rng = split_rng(seed, strategy)
    need = None
    if strategy == "random":
        labels = assign_random(poses, r, rng)
    elif strategy == "block":
        labels = assign_blocks(poses, r, rng)
    elif strategy == "region":
        need = _dataset_buffer(manifest, poses)
        cell = DEFAULT_CELL if cell is None else cell
        buffer = need if buffer is None else buffer
        labels = assign_regions(poses, r, rng, cell, buffer)
    else:
        assert test_city is not None
        labels = assign_cities(poses, r, rng, test_city, val_city)
    leakage = leakage_report(poses, labels)
    raw[SPLIT_COLUMN] = labels.to_numpy()
    blocks = poses.assign(split=labels).drop_duplicates(["city_id", "block_x", "block_y", "split"])
    report = SplitReport(
        root=root,
        strategy=strategy,
        seed=seed,
        ratios=None if strategy == "city" and val_city is not None else r,
        cell=cell,
        buffer=buffer,
        buffer_required=need,
        test_city=test_city,
        val_city=val_city,
        counts={k: int((labels == k).sum()) for k in SPLIT_VALUES},
        blocks={k: int((blocks["split"] == k).sum()) for k in SPLIT_VALUES},
        leakage=leakage,
    )
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(raw))
        stage.replace_dir(SPLITS_DIR)
        for name in SPLITS:
            stage.write_text(
                f"{SPLITS_DIR}/{name}.csv", table_to_csv(raw[raw[SPLIT_COLUMN] == name])
            )
        section = report.section()
        stage.write_json(
            LEAKAGE_JSON,
            {
                "strategy": strategy,
                "seed": seed,
                "counts": report.counts,
                "leakage": leakage,
                "definitions": LEAKAGE_DEFINITIONS,
            },
        )
        update_manifest(stage, {"split": section})
    report.seconds = time.perf_counter() - t0
    return report
