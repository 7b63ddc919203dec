"""Tests for query epochs of synthetic cities (``bearing_data.sources.synth.generate_query_epoch``).

Cities are 1024 px at 0.25 m (256 m: a few hundred buildings) and cached per module. The
expected values come from the reference city (``generate_city``), its DSM and image
statistics, never from the epoch code itself.
"""

from __future__ import annotations

from functools import cache
from itertools import pairwise

import cv2
import numpy as np
import pytest
from jsonschema import Draft202012Validator
from numpy.typing import NDArray

from bearing_data.io.codecs import json_bytes
from bearing_data.schemas import load_schema, validator
from bearing_data.seeds import query_epoch_stream
from bearing_data.sources.synth import (
    DEFAULT_GAP,
    QueryEpoch,
    QueryEpochSpec,
    SyntheticCity,
    generate_city,
    generate_query_epoch,
)

SIZE, GSD = 1024, 0.25
SEEDS = (0, 1, 2, 3)


@cache
def city(seed: int) -> SyntheticCity:
    return generate_city(SIZE, GSD, seed)


@cache
def epoch(seed: int, spec: QueryEpochSpec) -> QueryEpoch:
    return generate_query_epoch(SIZE, GSD, seed, spec)


def grey(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)


def mean_abs_grey(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    return float(np.abs(grey(a) - grey(b)).mean())


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_gap_zero_is_the_reference_byte_for_byte(seed: int) -> None:
    ref, e = city(seed), epoch(seed, QueryEpochSpec(gap=0.0))
    assert e.rgb.dtype == np.uint8 and e.rgb.shape == ref.rgb.shape
    assert e.rgb.tobytes() == ref.rgb.tobytes()
    assert e.dsm.tobytes() == ref.dsm.tobytes()
    assert not e.change_mask.any()


def test_same_seed_same_bytes_and_other_seed_other_epoch() -> None:
    spec = QueryEpochSpec(gap=0.6)
    a = generate_query_epoch(512, GSD, 5, spec)
    b = generate_query_epoch(512, GSD, 5, spec)
    assert a.rgb.tobytes() == b.rgb.tobytes()
    assert np.array_equal(a.change_mask, b.change_mask)
    assert a.params == b.params
    other = generate_query_epoch(512, GSD, 6, spec)
    assert mean_abs_grey(a.rgb, other.rgb) > 20


@pytest.mark.parametrize("seed", SEEDS)
def test_default_gap_differs_clearly_and_gap_one_more(seed: int) -> None:
    ref = city(seed).rgb
    default = epoch(seed, QueryEpochSpec())
    assert default.params["gap"] == DEFAULT_GAP
    assert mean_abs_grey(default.rgb, ref) >= 15
    assert mean_abs_grey(epoch(seed, QueryEpochSpec(gap=1.0)).rgb, ref) >= 30


def _building_outlines(ref_dsm: NDArray[np.float32], e: QueryEpoch) -> NDArray[np.bool_]:
    """Edge pixels of raised structures of the reference DSM (a step > 2 m within 3 px) on
    ground that did not change: the epoch's DSM equals the reference's all around, and the
    change mask is at least 6 px away."""
    kernel = np.ones((3, 3), np.uint8)
    step = cv2.dilate(ref_dsm, kernel) - cv2.erode(ref_dsm, kernel) > 2.0
    same = cv2.dilate((e.dsm != ref_dsm).astype(np.uint8), np.ones((7, 7), np.uint8)) == 0
    far = cv2.dilate(e.change_mask.astype(np.uint8), np.ones((13, 13), np.uint8)) == 0
    return np.asarray(step & same & far)


def _best_shift(
    grad: NDArray[np.float32], outline: NDArray[np.bool_], reach: int = 3
) -> tuple[int, int]:
    """The (dx, dy) that puts the most image gradient on the outline pixels."""
    ys, xs = np.nonzero(outline)
    h, w = grad.shape
    best, arg = -1.0, (0, 0)
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            score = float(grad[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)].mean())
            if score > best:
                best, arg = score, (dx, dy)
    return arg


def _gradient(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    g = cv2.GaussianBlur(grey(rgb), (0, 0), 1.0)
    return np.asarray(np.hypot(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1)))


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_unchanged_building_edges_align_within_one_pixel(seed: int) -> None:
    ref, e = city(seed), epoch(seed, QueryEpochSpec())
    outline = _building_outlines(ref.dsm, e)
    grad = _gradient(e.rgb)
    tiles = 0
    for y in range(0, SIZE, 256):
        for x in range(0, SIZE, 256):
            part = np.zeros_like(outline)
            part[y : y + 256, x : x + 256] = outline[y : y + 256, x : x + 256]
            if part.sum() < 300:
                continue
            tiles += 1
            dx, dy = _best_shift(grad, part)
            assert max(abs(dx), abs(dy)) <= 1, (x, y, dx, dy)
            # the check sees a misregistration: the same query moved by 3 px fails it
            moved = np.roll(grad, (3, -3), axis=(0, 1))
            mdx, mdy = _best_shift(moved, part)
            assert (mdx, mdy) == (-3, 3), (x, y, mdx, mdy)
    assert tiles >= 4


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_change_mask_covers_every_changed_object(seed: int) -> None:
    """With ground changes only, every pixel whose surface height changed (a building gone or
    new, a car or boat moved) is in the mask, and the mask is not much larger than that."""
    spec = QueryEpochSpec(
        buildings_removed=0.2, buildings_added=0.2, transients_moved=0.5, roofs_recoloured=0.0
    )
    ref, e = city(seed), epoch(seed, spec)
    assert e.params["n_buildings_removed"] > 0 and e.params["n_buildings_added"] > 0
    moved = np.abs(e.dsm - ref.dsm) > 0.5
    assert moved.sum() > 1000
    assert e.change_mask[moved].mean() > 0.995
    assert e.change_mask.sum() < 2.0 * moved.sum()
    # sun, season, texture and sensor are global: they change the image, not the mask
    global_only = epoch(seed, QueryEpochSpec(sun_azimuth_deg=10.0, season=1.0, texture=1.0,
                                             blur_px=1.0, noise=5.0, jpeg_quality=50))  # fmt: skip
    assert not global_only.change_mask.any()
    assert mean_abs_grey(global_only.rgb, ref.rgb) > 10


def test_recoloured_roofs_are_masked_and_change_colour_there() -> None:
    ref, e = city(1), epoch(1, QueryEpochSpec(roofs_recoloured=0.5))
    assert e.params["n_roofs_recoloured"] > 10
    assert e.dsm.tobytes() == ref.dsm.tobytes()
    diff = np.abs(e.rgb.astype(np.int16) - ref.rgb.astype(np.int16)).sum(axis=2)
    inside = diff[e.change_mask]
    assert np.median(inside) > 40
    # outside the recoloured roofs only their soft edges (the final 0.45 px blur) differ
    ring = cv2.dilate(e.change_mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert not diff[~ring].any()


def test_a_larger_gap_changes_a_superset_of_the_ground() -> None:
    masks = [epoch(2, QueryEpochSpec(gap=g)).change_mask for g in (0.25, 0.5, 1.0)]
    for small, large in pairwise(masks):
        assert small.sum() < large.sum()
        assert not (small & ~large).any()


def test_explicit_parameters_override_the_preset_and_are_recorded() -> None:
    spec = QueryEpochSpec(gap=0.5, sun_azimuth_deg=123.0, jpeg_quality=0)
    p = epoch(0, spec).params
    assert p["sun_azimuth_deg"] == 123.0 and p["jpeg_quality"] == 0
    assert p["explicit"] == ["jpeg_quality", "sun_azimuth_deg"]
    assert p["season"] == pytest.approx(0.5)  # the preset's value
    only = generate_query_epoch(512, GSD, 0, QueryEpochSpec(noise=4.0)).params
    assert only["gap"] == 0.0 and only["noise"] == 4.0 and only["season"] == 0.0
    keys = {"sun_elevation_deg", "blur_px", "exposure", "white_balance", "gamma", "saturation",
            "texture", "transients_moved", "roofs_recoloured", "buildings_removed",
            "buildings_added", "reference_sun_azimuth_deg", "changed_fraction", "seed"}  # fmt: skip
    assert keys <= set(p)


def test_query_epoch_stream_is_apart_from_the_city_stages() -> None:
    states = {tuple(s.generate_state(4)) for s in np.random.SeedSequence(7).spawn(3)}
    parts = {tuple(query_epoch_stream(7, part).generate_state(4)) for part in ("sun", "cars")}
    assert len(parts) == 2 and not parts & states
    again = tuple(query_epoch_stream(7, "sun").generate_state(4))
    assert again in parts


def test_params_validate_against_their_schema_and_are_json() -> None:
    schema = load_schema("query-epoch")
    Draft202012Validator.check_schema(schema)
    assert schema["$id"].endswith("/query-epoch.schema.json") and schema["description"]
    check = validator("query-epoch")
    for spec in (QueryEpochSpec(gap=0.0), QueryEpochSpec(), QueryEpochSpec(gap=1.0)):
        params = epoch(1, spec).params
        assert not list(check.iter_errors(params)), spec
        assert json_bytes(params)
    bad = {**epoch(1, QueryEpochSpec()).params, "gap": 1.5}
    assert list(check.iter_errors(bad))
