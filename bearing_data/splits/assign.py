"""The four split strategies: each labels every row of a pose table ``train``, ``val``,
``test`` or ``excluded`` (see :mod:`bearing_data.splits` for what each does)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.errors import ParameterError
from bearing_data.splits.options import DEFAULT_CELL, SPLIT_VALUES, Ratios
from bearing_data.splits.poses import check_columns

__all__ = ["assign_blocks", "assign_cities", "assign_random", "assign_regions", "near"]

_TRAIN, _VAL, _TEST, _EXCLUDED = 0, 1, 2, 3
_LABELS = np.array(SPLIT_VALUES, dtype=object)

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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
    return pd.Series(_LABELS[codes], index=index, name=layout.SPLIT_COLUMN, dtype=object)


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
    check_columns(table, ("city_id", "block_x", "block_y"))
    gid, sizes = _group_codes(table, ["city_id", "block_y", "block_x"])
    return _labels(_cut_units(sizes, ratios, rng)[gid], table.index)


def near(mask: BoolArray, buffer: int) -> BoolArray:
    """Blocks within ``buffer`` blocks (Chebyshev distance) of a block of ``mask``."""
    if buffer <= 0 or not mask.any():
        return mask.copy()
    h, w = mask.shape
    pad = np.pad(mask, buffer)
    out = np.zeros_like(mask)
    for dy in range(2 * buffer + 1):
        for dx in range(2 * buffer + 1):
            out |= pad[dy : dy + h, dx : dx + w]
    return out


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

    def _sums(self, c: int, code: IntArray) -> IntArray:
        return np.bincount(code.ravel(), weights=self.weight[c].ravel(), minlength=4).astype(
            np.int64
        )

    def holding(
        self, c: int, cell: tuple[slice, slice], split: int, buffer: int, apart: bool
    ) -> tuple[IntArray, IntArray]:
        """Totals and the city's codes after holding ``cell`` out as ``split``.

        The cell's blocks become ``split``; with ``apart``, those within ``buffer`` of the
        other held-out split stay ``excluded`` (so val and test are as far apart as train is
        from either). Train blocks within ``buffer`` of the new blocks become ``excluded``.
        """
        code = self.code[c]
        inside = np.zeros(code.shape, dtype=bool)
        inside[cell] = True
        take = inside & ((code == _TRAIN) | (code == _EXCLUDED))
        if apart:
            other = (code != _TRAIN) & (code != _EXCLUDED) & (code != split)
            take &= ~near(other, buffer)
        new = code.copy()
        new[near(take, buffer) & (code == _TRAIN) & ~take] = _EXCLUDED
        new[take] = split
        return self.totals - self._sums(c, code) + self._sums(c, new), new

    def hold(self, c: int, codes: IntArray, totals: IntArray) -> None:
        self.code[c] = codes
        self.totals = totals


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
    apart: bool = True,
) -> pd.Series:
    """Cells of ``cell`` x ``cell`` blocks per city held out whole for test, then val; train
    blocks within ``buffer`` blocks of a held-out cell become ``excluded``, and (``apart``,
    the default) so do the blocks of a held-out cell within ``buffer`` of the other held-out
    split, so every pair of splits is ``buffer`` blocks apart.

    Cells are visited in a seeded shuffled order: the first goes to test, the next to val, and
    each later one to the split (test, val, or train by default) that brings the shares of the
    kept samples (train + val + test: the ratios hold among the samples a model uses) closest
    to the ratios, counting the samples its buffer would exclude. Train cells lose their
    blocks within the buffer of held-out cells. Without ``apart`` val and test may touch
    (the behaviour before val/test buffers: train is leak-free, val vs test is not).
    """
    if cell < 1 or buffer < 0:
        raise ParameterError(
            f"--cell {cell} / --buffer {buffer}: cell must be at least 1 and buffer at least 0"
        )
    check_columns(table, ("city_id", "block_x", "block_y"))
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
    for unit in rng.permutation(len(units)):
        c, cy, cx = (int(x) for x in units[unit])
        inner = (slice(cy * cell, cy * cell + cell), slice(cx * cell, cx * cell + cell))
        options = [(split, *grid.holding(c, inner, split, buffer, apart)) for split in held]
        empty = [o for o in options if grid.totals[o[0]] == 0]
        if empty:  # the first usable cells go to test, then val: each gets one
            choice = empty[0]
            if choice[1][choice[0]] == 0:
                continue  # every block of the cell is too close to the other split
        else:
            choice = min(options, key=lambda o: _share_error(o[1], target))
            if _share_error(choice[1], target) >= _share_error(grid.totals, target):
                continue  # the cell stays train
        grid.hold(c, choice[2], choice[1])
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
    missing = [_LABELS[k] for k in held if grid.totals[k] == 0]
    if missing:
        raise ParameterError(
            f"--cell {cell} with --buffer {buffer} leaves no {' or '.join(missing)} samples "
            "(every remaining cell is within the buffer of the other held-out split)",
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
    check_columns(table, ("city_id", "block_x", "block_y"))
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
