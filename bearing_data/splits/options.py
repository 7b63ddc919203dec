"""Split parameters: strategies, ratios, the region buffer the grid needs, and their checks.

Every value a caller (the ``split`` command or Python) gives :func:`~bearing_data.splits.
split_dataset` is checked here, so both get the same errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from bearing_data import layout
from bearing_data.errors import ParameterError

__all__ = [
    "DEFAULT_CELL",
    "DEFAULT_RATIOS",
    "LEAKAGE_PAIRS",
    "SEED_DERIVATION",
    "SPLIT_VALUES",
    "STRATEGIES",
    "Ratios",
    "check_options",
    "check_ratios",
    "parse_ratios",
    "required_buffer",
]

#: Values of the ``split`` column of metadata.csv.
SPLIT_VALUES: tuple[str, ...] = (*layout.SPLITS, layout.EXCLUDED)
STRATEGIES: tuple[str, ...] = ("random", "block", "region", "city")
DEFAULT_RATIOS: tuple[float, float, float] = (0.7, 0.2, 0.1)
DEFAULT_CELL = 2
#: (query split, reference split) pairs of the leakage report.
LEAKAGE_PAIRS: tuple[tuple[str, str], ...] = (("val", "train"), ("test", "train"), ("test", "val"))
SEED_DERIVATION = (
    "numpy.random.default_rng(numpy.random.SeedSequence(seed, spawn_key=(stream,))) with "
    "stream = first 4 bytes (little-endian) of sha256('split:' + strategy)"
)


class Ratios(NamedTuple):
    """Shares of the samples for train, val and test (non-negative, summing to 1)."""

    train: float
    val: float
    test: float

    def text(self) -> str:
        return ",".join(f"{r:g}" for r in self)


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


def check_options(
    strategy: str,
    ratios: Sequence[float] | str | None,
    *,
    seed: int | None = None,
    cell: int | None = None,
    buffer: int | None = None,
    test_city: str | None = None,
    val_city: str | None = None,
    val_test_buffer: bool | None = None,
) -> Ratios:
    """Check a split's options against its strategy; the ratios it uses (text like
    ``"0.7,0.2,0.1"`` is parsed; ``None`` is :data:`DEFAULT_RATIOS`)."""
    if isinstance(ratios, str):
        ratios = parse_ratios(ratios)
    if strategy not in STRATEGIES:
        raise ParameterError(
            f"--strategy '{strategy}' is unknown", f"choose one of {', '.join(STRATEGIES)}"
        )
    for name, value, allowed in (
        ("--cell", cell, "region"),
        ("--buffer", buffer, "region"),
        ("--test-city", test_city, "city"),
        ("--val-city", val_city, "city"),
        ("--val-test-buffer", val_test_buffer, "region"),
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
    return check_ratios(DEFAULT_RATIOS if ratios is None else ratios, strategy)
