"""Train/val/test splits of a dataset, and a report of how much they leak.

Strategies (each returns one label per sample: ``train``, ``val``, ``test`` or ``excluded``):

- ``random``: samples shuffled and cut at the ratios (the paper's 7:2:1). Neighbouring samples
  of one block land in different splits, so nearly every test view overlaps a training view.
- ``block``: whole blocks shuffled and assigned. No block is split, but neighbouring blocks
  share tiles and their views overlap, which the leakage report shows.
- ``region``: square cells of ``cell`` x ``cell`` blocks (per city) held out whole for test or
  val; every training block within ``buffer`` blocks (Chebyshev distance, in block indices) of
  a held-out block is relabelled ``excluded`` (used by no split), and so is every block of a
  held-out cell within ``buffer`` of the other held-out split (``val_test_buffer``, the
  default), so val vs test is as clean as train vs either. The ratios are met among the kept
  samples (train + val + test). The default buffer is the smallest that makes footprint
  overlap and shared tiles impossible, from the grid geometry (:func:`required_buffer`): 2
  blocks at the default 256 px tiles and patches. The report says what the buffers cost
  (excluded samples, count and share).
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
:func:`bearing_data.geometry.patch_corners`; the test is
:func:`bearing_data.geometry.overlaps_any`) overlaps with positive area the footprint of any
sample of the second split in the same city, and the share with one of its tiles p1..p4 among
the tiles of the second split's blocks. :func:`split_dataset` writes the ``split`` column into
``metadata.csv``, ``splits/{train,val,test}.csv``, ``splits/leakage.json`` (with the
buffers' ``cost``) and the manifest's ``split`` section.

Modules: :mod:`~bearing_data.splits.options` (strategies, ratios, buffer, their checks),
:mod:`~bearing_data.splits.poses` (the columns read), :mod:`~bearing_data.splits.assign` (the
strategies), :mod:`~bearing_data.splits.leakage` (the report), :mod:`~bearing_data.splits.dataset`
(:func:`split_dataset`), :mod:`~bearing_data.splits.fingerprint` (the dataset and split
fingerprint a trained model records, :func:`dataset_fingerprint`). Split names and folders
are :mod:`bearing_data.layout`'s.
"""

from bearing_data.splits.assign import assign_blocks, assign_cities, assign_random, assign_regions
from bearing_data.splits.dataset import SplitReport, split_dataset
from bearing_data.splits.fingerprint import (
    FINGERPRINT_FORMAT,
    SplitFingerprint,
    check_fingerprint,
    dataset_fingerprint,
    resplit_command,
)
from bearing_data.splits.leakage import LEAKAGE_DEFINITIONS, leakage_report
from bearing_data.splits.options import (
    DEFAULT_CELL,
    DEFAULT_RATIOS,
    LEAKAGE_PAIRS,
    SEED_DERIVATION,
    SPLIT_VALUES,
    STRATEGIES,
    Ratios,
    check_options,
    check_ratios,
    parse_ratios,
    required_buffer,
)
from bearing_data.splits.poses import pose_table

__all__ = [
    "DEFAULT_CELL",
    "DEFAULT_RATIOS",
    "FINGERPRINT_FORMAT",
    "LEAKAGE_DEFINITIONS",
    "LEAKAGE_PAIRS",
    "SEED_DERIVATION",
    "SPLIT_VALUES",
    "STRATEGIES",
    "Ratios",
    "SplitFingerprint",
    "SplitReport",
    "assign_blocks",
    "assign_cities",
    "assign_random",
    "assign_regions",
    "check_fingerprint",
    "check_options",
    "check_ratios",
    "dataset_fingerprint",
    "leakage_report",
    "parse_ratios",
    "pose_table",
    "required_buffer",
    "resplit_command",
    "split_dataset",
]
