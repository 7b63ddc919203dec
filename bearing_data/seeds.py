"""Every random stream of the toolkit, derived per work unit from the recipe's seed.

Output never depends on worker count or order: each unit (a block, a sample, a route, a split)
seeds its own generator from ``numpy.random.SeedSequence(seed, spawn_key=...)``, with text
(city ids, sample ids, condition names, strategies) turned into integers by :func:`text_key`.

=============  ==============================================================================
stream         derivation
=============  ==============================================================================
block poses    ``SeedSequence(seed, spawn_key=(city_key(city), bx, by))``
UAV views      ``SeedSequence(seed, spawn_key=(city_key(city), bx, by, UAV_STREAM + k, i))``
navigation     ``SeedSequence(seed, spawn_key=(city_key(city), NAV_UAV_STREAM, u, v, heading))``
routes         ``SeedSequence(seed, spawn_key=(city_key(city), i))``
weather        ``SeedSequence(seed, spawn_key=(text_key(sample_id, 8), 0))``, first 64-bit word
               (:func:`weather_seed`); its place in the paper protocol's draw: the same with
               ``1`` (:func:`weather_rank`); per condition (and ``mixed``'s pick)
               ``SeedSequence(sample_seed, spawn_key=(text_key(condition, 8),))``
               (:func:`condition_stream`)
splits         ``SeedSequence(seed, spawn_key=(text_key('split:' + strategy, 4),))``
bootstrap      ``SeedSequence(seed, spawn_key=(text_key('bootstrap:' + stream, 4),))``, stream
               ``localization``, ``navigation`` (confidence intervals: :func:`bootstrap_rng`)
query epoch    ``SeedSequence(city_seed, spawn_key=(QUERY_EPOCH_STREAM, text_key(part, 4)))``
               per part of a synthetic city's query epoch (``sun``, ``buildings``, ...), from
               the city's own ``synthetic.seed`` (:func:`query_epoch_stream`); the city's own
               stages are ``SeedSequence(city_seed).spawn(3)`` (spawn keys 0, 1, 2)
=============  ==============================================================================

The key widths (4 bytes for ids in spawn keys next to block indices, 8 bytes for weather) are
part of the published derivations: changing one changes every dataset built since.
"""

from __future__ import annotations

import hashlib

import numpy as np

from bearing_data.geometry import BlockIndex

__all__ = [
    "NAV_UAV_STREAM",
    "QUERY_EPOCH_STREAM",
    "UAV_STREAM",
    "block_seed",
    "bootstrap_rng",
    "city_key",
    "condition_stream",
    "query_epoch_stream",
    "route_rng",
    "split_rng",
    "text_key",
    "uav_seed",
    "view_seed",
    "weather_rank",
    "weather_seed",
]


def text_key(text: str, nbytes: int = 4) -> int:
    """A stable integer for a text: the first ``nbytes`` of its sha256, little-endian."""
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:nbytes], "little")


def city_key(city_id: str) -> int:
    """A stable 32-bit integer for a city id (part of every block's seed)."""
    return text_key(city_id, 4)


def block_seed(seed: int, city_id: str, block: BlockIndex) -> np.random.SeedSequence:
    """The seed sequence of one block's work unit."""
    return np.random.SeedSequence(seed, spawn_key=(city_key(city_id), block.block_x, block.block_y))


def split_rng(seed: int, strategy: str) -> np.random.Generator:
    """The generator of a split strategy."""
    stream = text_key(f"split:{strategy}", 4)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(stream,)))


def bootstrap_rng(seed: int, stream: str) -> np.random.Generator:
    """The generator of a bootstrap (``localization``, ``navigation``): the replicates of a
    confidence interval, the same for every method scored with the same seed, so two methods
    on the same samples are resampled jointly."""
    key = text_key(f"bootstrap:{stream}", 4)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


def _first_word(seq: np.random.SeedSequence) -> int:
    return int(seq.generate_state(1, np.uint64)[0])


def weather_seed(seed: int, sample_id: str) -> int:
    """The weather augmentation seed of one sample."""
    return _first_word(np.random.SeedSequence(seed, spawn_key=(text_key(sample_id, 8), 0)))


def weather_rank(seed: int, sample_id: str) -> int:
    """Where a sample falls in the paper protocol's draw (a stream apart from its image seed)."""
    return _first_word(np.random.SeedSequence(seed, spawn_key=(text_key(sample_id, 8), 1)))


def condition_stream(sample_seed: int, condition: str) -> np.random.SeedSequence:
    """The seed sequence of one weather condition (or of ``mixed``'s pick) for a sample."""
    return np.random.SeedSequence(sample_seed, spawn_key=(text_key(condition, 8),))


#: Spawn-key word that separates a sample's UAV stream from its block's pose stream.
UAV_STREAM = 0x55415600
#: Spawn-key word of the navigation views' seeds (apart from the dataset's own UVP seeds).
NAV_UAV_STREAM = 0x4E415600


def uav_seed(
    seed: int, city_id: str, block_x: int, block_y: int, index: int, offset: int = 0
) -> np.random.SeedSequence:
    """The seed of one sample's UAV view: independent of sample order, blocks and workers."""
    return np.random.SeedSequence(
        seed, spawn_key=(city_key(city_id), block_x, block_y, UAV_STREAM + offset, index)
    )


def view_seed(
    seed: int, city_id: str, u: float, v: float, heading_deg: float
) -> np.random.SeedSequence:
    """The seed of the navigation view at a pose (the ``navigation`` row above): u, v and
    the heading in hundredths of a pixel / degree, so the same pose gets the same view
    whatever the route, method or order."""
    key = [round(c * 100) % 2**32 for c in (u, v, heading_deg % 360.0)]
    return np.random.SeedSequence(seed, spawn_key=(city_key(city_id), NAV_UAV_STREAM, *key))


def route_rng(seed: int, city_id: str, index: int) -> np.random.Generator:
    """The generator of a city's ``index``-th generated route."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(city_key(city_id), index)))


#: Spawn-key word of a synthetic city's query epoch (apart from the city's own three stages).
QUERY_EPOCH_STREAM = 0x51455000


def query_epoch_stream(city_seed: int, part: str) -> np.random.SeedSequence:
    """The seed of one part of a synthetic city's query epoch: from the city's seed alone, so
    the epoch is the same whatever the recipe seed, worker or order; one stream per part, so
    changing one parameter never changes the draws of another."""
    return np.random.SeedSequence(city_seed, spawn_key=(QUERY_EPOCH_STREAM, text_key(part, 4)))
