"""albumentations 2.0.8's ``RandomFog``, the same bytes from the same seed, about 30x faster.

The stock transform draws ~1,000 fog discs one ``randint`` at a time and blends each over a copy
of the whole image. Here the draws come in bulk from the same streams and the blend is a
look-up: each ``cv2.addWeighted`` blend turns a pixel inside a disc into ``f(v)`` and leaves one
outside it unchanged, so the result at a pixel is ``f`` applied ``n`` times, where ``n`` is the
number of discs over it. :func:`add_fog` counts the discs (their ``cv2.circle`` row spans as
+1/-1 marks, one integral image) and looks the result up in a table of ``f^n(v)`` made by
``cv2.addWeighted`` itself, so the float rounding is OpenCV's own. Anything these shortcuts do
not cover (a Python whose ``random`` draws otherwise, a blend that moves pixels outside a disc)
takes the stock code path instead; the bytes never change.
"""

from __future__ import annotations

import random
from functools import cache, lru_cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["add_fog", "fog_particles", "fog_particles_stock"]

#: albumentations' RandomFog: the foggy area shrinks by this share per round, at most this often.
_SHRINK = 0.1
_MAX_ROUNDS = 10

Int64s = NDArray[np.int64]


def fog_regions(height: int, width: int, intensity: float) -> list[tuple[int, int, int, int, int]]:
    """RandomFog's rounds: ``(x_low, x_count, y_low, y_count, particles)`` each.

    A particle of a round is at ``(randint(x_low, x_low + x_count - 1), randint(y_low, ...))``.
    """
    fog_region_size = max(1, int(width // 3 * intensity))
    center_x, center_y = int(width / 2 - 0.5), int(height / 2 - 0.5)  # fgeometric.center
    cur_w, cur_h = width, height
    rounds = []
    for _ in range(_MAX_ROUNDS):
        if not (cur_w > fog_region_size and cur_h > fog_region_size):
            break
        count = int(cur_w * cur_h / (fog_region_size * fog_region_size) * intensity * 10)
        rounds.append((center_x - cur_w // 2, 2 * (cur_w // 2) + 1,
                       center_y - cur_h // 2, 2 * (cur_h // 2) + 1, count))  # fmt: skip
        cur_w, cur_h = int(cur_w * (1 - _SHRINK)), int(cur_h * (1 - _SHRINK))
    return rounds


def _radius_range(height: int, width: int, intensity: float) -> tuple[int, int]:
    """``get_fog_particle_radiuses``' bounds: radii are ``integers(low, high)``."""
    high = max(2, int(min(height, width) * 0.1 * intensity))
    return max(1, high // 2), high


def fog_particles_stock(
    py_random: random.Random,
    generator: np.random.Generator,
    shape: tuple[int, int],
    intensity: float,
) -> tuple[Int64s, Int64s]:
    """Particle positions (n x 2: x, y) and radii, drawn one at a time as albumentations does."""
    height, width = shape
    xy = [
        (py_random.randint(x0, x0 + nx - 1), py_random.randint(y0, y0 + ny - 1))
        for x0, nx, y0, ny, count in fog_regions(height, width, intensity)
        for _ in range(count)
    ]
    low, high = _radius_range(height, width, intensity)
    radii = [generator.integers(low, high) for _ in range(len(xy))]
    return np.array(xy, np.int64).reshape(-1, 2), np.array(radii, np.int64)


def _words(py_random: random.Random, count: int) -> NDArray[np.uint32]:
    """The next ``count`` 32-bit outputs of ``py_random``'s Mersenne Twister, in draw order."""
    if count <= 0:
        return np.empty(0, np.uint32)
    return np.frombuffer(py_random.getrandbits(32 * count).to_bytes(4 * count, "little"), "<u4")


def _bulk_randints(
    py_random: random.Random, rounds: list[tuple[int, int, int, int, int]]
) -> Int64s:
    """All rounds' ``randint`` pairs of a square image (the x and y ranges equal), in bulk.

    ``randint(lo, lo + n - 1)`` is ``lo + r`` for the first 32-bit word whose top
    ``k = n.bit_length()`` bits ``r`` are below ``n`` (CPython's ``_randbelow``): accepted words
    are read off a block of words, then the generator is left exactly where the one-at-a-time
    draws would leave it.
    """
    state = py_random.getstate()
    expect = [2 * c * (1 << n.bit_length()) // n for _, n, _, _, c in rounds]
    words = _words(py_random, sum(expect) + sum(expect) // 8 + 64)
    out: list[Int64s] = []
    pos = 0
    for (x0, n, y0, _, count), window in zip(rounds, expect, strict=True):
        if count == 0:
            continue
        shift = 32 - n.bit_length()
        window += window // 4 + 64  # the words this round should take, with a margin
        while True:
            if pos + window > words.size:
                words = np.concatenate([words, _words(py_random, pos + window - words.size)])
            accepted = np.flatnonzero((words[pos : pos + window] >> shift) < n)
            if accepted.size >= 2 * count:
                break
            window *= 2
        take = pos + accepted[: 2 * count]
        pair = (words[take] >> shift).astype(np.int64).reshape(count, 2)
        pair += np.array([x0, y0], np.int64)
        out.append(pair)
        pos = int(take[-1]) + 1
    py_random.setstate(state)
    if pos:
        py_random.getrandbits(32 * pos)  # where the one-at-a-time draws leave it
    return np.concatenate(out) if out else np.empty((0, 2), np.int64)


@cache
def _bulk_draws_match() -> bool:
    """Whether this Python's ``randint`` and numpy's ``integers`` draw as :func:`fog_particles`
    assumes (checked once, against the one-at-a-time draws, on both kinds of generator)."""
    stock = getattr(random.Random, "_randbelow_with_getrandbits", None)
    if stock is None or getattr(random.Random, "_randbelow", None) is not stock:
        return False
    rounds = [(-1, 257, -1, 257, 40), (3, 231, 3, 231, 30), (0, 5, 0, 5, 20), (7, 2, 7, 2, 9)]
    a, b = random.Random(20240519), random.Random(20240519)
    want = [(a.randint(x, x + n - 1), a.randint(y, y + n - 1))
            for x, n, y, _, c in rounds for _ in range(c)]  # fmt: skip
    got = _bulk_randints(b, rounds)
    g1, g2 = np.random.default_rng(7), np.random.default_rng(7)
    one = [int(g1.integers(3, 14)) for _ in range(50)]
    return (
        got.tolist() == [list(p) for p in want]
        and a.random() == b.random()
        and g2.integers(3, 14, size=50).tolist() == one
        and g1.integers(1 << 40) == g2.integers(1 << 40)
    )


def fog_particles(
    py_random: random.Random,
    generator: np.random.Generator,
    shape: tuple[int, int],
    intensity: float,
) -> tuple[Int64s, Int64s]:
    """:func:`fog_particles_stock`'s particles, drawn in bulk where the image is square."""
    height, width = shape
    rounds = fog_regions(height, width, intensity)
    if not all(nx == ny for _, nx, _, ny, _ in rounds) or not _bulk_draws_match():
        return fog_particles_stock(py_random, generator, shape, intensity)
    xy = _bulk_randints(py_random, rounds)
    low, high = _radius_range(height, width, intensity)
    return xy, generator.integers(low, high, size=len(xy)).astype(np.int64)


@lru_cache(maxsize=64)
def _disc_spans(radius: int) -> tuple[Int64s, Int64s, Int64s]:
    """Rows of ``cv2.circle(filled)``'s disc of ``radius``: offset dy, first x, one past last x."""
    side = 2 * radius + 3
    canvas = np.zeros((side, side), np.uint8)
    cv2.circle(canvas, (radius + 1, radius + 1), radius, 1, -1)
    rows, lo, hi = [], [], []
    for i in range(side):
        cols = np.flatnonzero(canvas[i])
        if cols.size:
            if cols[-1] - cols[0] + 1 != cols.size:  # never for a filled circle
                raise AssertionError(f"disc of radius {radius} has a gap in row {i}")
            rows.append(i - radius - 1)
            lo.append(cols[0] - radius - 1)
            hi.append(cols[-1] - radius)
    return np.array(rows, np.int64), np.array(lo, np.int64), np.array(hi, np.int64)


@lru_cache(maxsize=64)
def _span_tables(rmax: int, stride: int) -> tuple[Int64s, Int64s]:
    """Per radius (row) and disc row (column, ``-rmax..rmax``): the flat offsets, on a frame
    ``stride`` wide, of where the row's span starts and ends; 0 and 0 (cancelling) where a
    disc has no such row."""
    starts = np.zeros((rmax + 1, 2 * rmax + 1), np.int64)
    ends = np.zeros_like(starts)
    for r in range(rmax + 1):
        dy, lo, hi = _disc_spans(r)
        starts[r, dy + rmax] = dy * stride + lo
        ends[r, dy + rmax] = dy * stride + hi
    return starts, ends


def disc_counts(positions: Int64s, radii: Int64s, height: int, width: int) -> NDArray[np.float32]:
    """How many discs (``cv2.circle`` filled, centre ``positions`` = x, y) cover each pixel.

    Every disc row adds +1 where its span starts and -1 one past its end, on a frame padded so
    no span needs clipping; a row-wise running sum of those marks is the count. The running sum
    is the row difference of one ``cv2.integral`` (exact: the sums stay far below 2**24).
    """
    rmax = int(radii.max())
    pad = rmax + 2 + max(0, -int(positions.min()), int(positions[:, 0].max()) - width,
                         int(positions[:, 1].max()) - height)  # fmt: skip
    wp, hp = width + 2 * pad, height + 2 * pad
    starts, ends = _span_tables(rmax, wp)
    base = ((positions[:, 1] + pad) * wp + positions[:, 0] + pad)[:, None]
    size = hp * wp
    marks = np.bincount((base + starts[radii]).ravel(), minlength=size)
    marks -= np.bincount((base + ends[radii]).ravel(), minlength=size)
    total = cv2.integral(marks.astype(np.float32).reshape(hp, wp), sdepth=cv2.CV_32F)
    cols = slice(pad + 1, pad + 1 + width)
    return np.asarray(total[pad + 1 : pad + 1 + height, cols] - total[pad : pad + height, cols])


def _blend_table(alpha: float, levels: int) -> NDArray[np.uint8] | None:
    """Row ``n``: ``v`` after ``n`` blends with white (``cv2.addWeighted``, as add_fog does);
    None where a blend of a pixel with itself changes it (then the look-up is not exact)."""
    row = np.arange(256, dtype=np.uint8)[None, :]
    if not np.array_equal(cv2.addWeighted(row, alpha, row, 1 - alpha, 0), row):
        return None
    table = np.empty((levels + 1, 256), np.uint8)
    table[0] = row
    white = np.full_like(row, 255)
    for n in range(levels):
        table[n + 1] = cv2.addWeighted(white, alpha, table[n : n + 1], 1 - alpha, 0)
    return table


def _blur_size(height: int, width: int) -> int:
    size = max(3, min(height, width) // 30)
    return size + 1 - size % 2


def add_fog(
    img: NDArray[np.uint8],
    intensity: float,
    alpha_coef: float,
    positions: Any,
    radii: Any,
) -> NDArray[np.uint8]:
    """albumentations 2.0.8's ``add_fog`` (RGB uint8), byte for byte.

    ``positions`` are the particles' (x, y), ``radii`` their radii (lists or arrays).
    """
    height, width = img.shape[:2]
    pos = np.asarray(positions, np.int64).reshape(-1, 2)
    rad = np.asarray(radii, np.int64).reshape(-1)
    alpha = alpha_coef * intensity
    out = np.ascontiguousarray(img)
    if rad.size:
        counts = disc_counts(pos, rad, height, width)
        table = _blend_table(alpha, int(counts.max()))
        if table is None:
            return _stock_add_fog(img, intensity, alpha_coef, pos, rad)
        # out[y, x, c] = table[counts[y, x], img[y, x, c]]: a nearest-neighbour remap of the
        # table, with the pixel value as column and the disc count as row (exact integers).
        column = out.reshape(height, width * 3).astype(np.float32)
        row = cv2.merge([counts] * 3).reshape(height, width * 3)
        looked = cv2.remap(table, column, row, cv2.INTER_NEAREST)
        out = np.asarray(looked, dtype=np.uint8).reshape(img.shape)
    blur = _blur_size(height, width)
    return np.asarray(cv2.GaussianBlur(out, (blur, blur), 0), dtype=np.uint8)


def _stock_add_fog(
    img: NDArray[np.uint8], intensity: float, alpha_coef: float, pos: Int64s, rad: Int64s
) -> NDArray[np.uint8]:
    """albumentations' own loop: each disc drawn on a copy of the image, blended over all of it."""
    result = img.copy()
    height, width = result.shape[:2]
    alpha = alpha_coef * intensity
    for (x, y), r in zip(pos.tolist(), rad.tolist(), strict=True):
        overlay = result.copy()
        cv2.circle(overlay, (x, y), r, (255, 255, 255), -1)
        cv2.addWeighted(overlay, alpha, result, 1 - alpha, 0, dst=result)
    blur = _blur_size(height, width)
    return np.asarray(cv2.GaussianBlur(result, (blur, blur), 0), dtype=np.uint8)
