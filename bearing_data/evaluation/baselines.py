"""Baseline localizers, all behind the :class:`~bearing_data.evaluation.localizer.Localizer`
interface, and the runner that applies any localizer to a split of a dataset.

* ``m2t-oracle`` -- match-to-tile with perfect retrieval: the centre of the true nearest tile.
* ``m2t-retrieval`` -- match-to-tile by a classical rotation-invariant descriptor (colour
  histogram plus gradient-magnitude and dominant-orientation-aligned gradient-orientation
  histograms over the inscribed disc): the centre of the most similar of the four tiles.
* ``feature-matching`` -- SIFT keypoints of the query against the block's 2x2 tile mosaic,
  Lowe's ratio test, a RANSAC similarity transform (rotation, uniform scale, translation):
  the query centre and "up" direction mapped into the mosaic give position and heading.
  When matching fails, the block centre with no heading (counted as ``failed``).
* ``oracle+noise`` -- the true pose plus Gaussian position (metres, per axis) and heading
  (degrees) noise, for calibrating the metrics and the navigation benchmark.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, cast

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.errors import ParameterError
from bearing_data.geometry import P_SLOT_OFFSETS, BlockIndex, heading_to_vector
from bearing_data.io.codecs import read_image
from bearing_data.progress import NULL_PROGRESS, Progress

from .dataset import EvalDataset, query_column
from .localizer import (
    NO_IMAGE,
    BaseLocalizer,
    BlockContext,
    ImageBGR,
    Localizer,
    Pose,
    Prediction,
)
from .metrics import quadrant
from .predictions import predictions_frame
from .registry import make_localizer, register_localizer

__all__ = [
    "BASELINES",
    "FeatureMatching",
    "M2TOracle",
    "M2TRetrieval",
    "OracleNoise",
    "RunStats",
    "corner_distance_cdf",
    "describe",
    "descriptor_distance",
    "m2t_oracle_expectation",
    "predict_rows",
    "run_baseline",
    "subsample",
]

#: The baselines ``bearing-data benchmark`` runs by default, in table order.
BASELINES: tuple[str, ...] = ("m2t-oracle", "m2t-retrieval", "feature-matching")


def _need_truth(block: BlockContext, name: str) -> Pose:
    if block.truth is None:
        raise ParameterError(f"localizer '{name}' needs the true pose, which was not given")
    return block.truth


class M2TOracle(BaseLocalizer):
    """The centre of the true nearest tile: match-to-tile with perfect retrieval."""

    name = "m2t-oracle"
    has_heading = False
    uses_images = False
    uses_truth = True

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        truth = _need_truth(block, self.name)
        x, y = block.to_norm(truth.u, truth.v)
        sx, sy = P_SLOT_OFFSETS[int(quadrant(x, y))]
        half_tile = block.tile_size / 2 / block.norm_unit  # tile centre offset, normalised
        return Prediction(sx * half_tile, sy * half_tile, extra={"slot": int(quadrant(x, y)) + 1})


class OracleNoise(BaseLocalizer):
    """The true pose plus Gaussian noise: ``sigma_m`` per axis (metres), ``sigma_deg``."""

    name = "oracle+noise"
    has_heading = True
    uses_images = False
    uses_truth = True

    def __init__(self, sigma_m: float = 0.0, sigma_deg: float = 0.0, seed: int = 0) -> None:
        values = {"sigma_m": sigma_m, "sigma_deg": sigma_deg, "seed": seed}
        for key, value in values.items():
            try:
                float(value)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"--param {key}={value} is not a number", f"write it like {key}=5"
                ) from None
        self.sigma_m = float(sigma_m)
        self.sigma_deg = float(sigma_deg)
        if self.sigma_m < 0 or self.sigma_deg < 0:
            raise ParameterError("oracle+noise sigmas must be >= 0")
        self.rng = np.random.default_rng(int(seed))

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        truth = _need_truth(block, self.name)
        dx, dy, dh = self.rng.normal(0.0, 1.0, 3)
        px = self.sigma_m / block.gsd_m
        x, y = block.to_norm(truth.u + dx * px, truth.v + dy * px)
        c, s = heading_to_vector(truth.heading_deg + dh * self.sigma_deg)
        return Prediction(x, y, c, s)


def corner_distance_cdf(r: float, side: float) -> float:
    """P(d <= r) for the distance d from a uniform point of a square of side ``side`` to one
    of its corners (docs/evaluation.md derives it)."""
    a = side
    if r <= 0:
        return 0.0
    if r <= a:
        return math.pi * r * r / (4 * a * a)
    if r < a * math.sqrt(2):
        return (a * math.sqrt(r * r - a * a) + r * r * (math.pi / 4 - math.acos(a / r))) / (a * a)
    return 1.0


def m2t_oracle_expectation(
    side_m: float, radii: tuple[int, ...] = (5, 10, 15, 20, 25, 30)
) -> dict[str, Any]:
    """Expected MLE, MedLE and LSR@r (%) of ``m2t-oracle`` for poses uniform in the sampling
    area: each quadrant is a square of side ``side_m`` (T/2 on the ground) and the prediction,
    the tile centre, is its corner opposite the block centre."""
    a = side_m
    lo, hi = 0.0, a * math.sqrt(2)
    for _ in range(100):  # median by bisection of the CDF
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if corner_distance_cdf(mid, a) < 0.5 else (lo, mid)
    return {
        "mle_m": a * (math.sqrt(2) + math.log(1 + math.sqrt(2))) / 3,
        "medle_m": (lo + hi) / 2,
        "lsr": {r: 100.0 * corner_distance_cdf(r, a) for r in radii},
    }


# ----------------------------------------------------------------------------- descriptors
def _disc_mask(h: int, w: int) -> NDArray[np.uint8]:
    yy, xx = np.mgrid[0:h, 0:w]
    r = min(h, w) / 2
    inside = (xx + 0.5 - w / 2) ** 2 + (yy + 0.5 - h / 2) ** 2 <= r * r
    return np.asarray(inside.astype(np.uint8) * 255, dtype=np.uint8)


@dataclass(frozen=True)
class _Descriptor:
    colour: NDArray[np.float64]
    magnitude: NDArray[np.float64]
    orientation: NDArray[np.float64]


def _l1(v: NDArray[Any]) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64).ravel()
    s = a.sum()
    return a / s if s > 0 else a


def _chi2(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    d = a + b
    m = d > 0
    return float(0.5 * np.sum((a[m] - b[m]) ** 2 / d[m]))


def describe(image_bgr: ImageBGR, orientation_bins: int = 36) -> _Descriptor:
    """Rotation-invariant descriptor of an image's inscribed disc."""
    h, w = image_bgr.shape[:2]
    mask = _disc_mask(h, w)
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    colour = cv2.calcHist([hsv], [0, 1, 2], mask, [12, 4, 4], [0, 180, 0, 256, 0, 256])
    gray = cv2.GaussianBlur(cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY), (0, 0), 1.0)
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)[mask > 0]
    ang = np.arctan2(gy, gx)[mask > 0]
    mag_hist, _ = np.histogram(np.log1p(mag), bins=16, range=(0.0, math.log1p(1100.0)))
    ori_hist, _ = np.histogram(ang, bins=orientation_bins, range=(-math.pi, math.pi), weights=mag)
    ori_hist = np.roll(ori_hist, -int(np.argmax(ori_hist)))  # dominant orientation first
    return _Descriptor(_l1(colour), _l1(mag_hist), _l1(ori_hist))


def descriptor_distance(a: _Descriptor, b: _Descriptor) -> float:
    """Chi-square distance, colour weighted 0.5, each gradient part 0.25."""
    return (
        0.5 * _chi2(a.colour, b.colour)
        + 0.25 * _chi2(a.magnitude, b.magnitude)
        + 0.25 * _chi2(a.orientation, b.orientation)
    )


class _BlockCache:
    """A small LRU cache keyed by (city, block_x, block_y)."""

    def __init__(self, size: int = 64) -> None:
        self.size = size
        self.items: OrderedDict[tuple[str, int, int], Any] = OrderedDict()

    def get(self, block: BlockContext, make: Callable[[], Any]) -> Any:
        key = (block.city_id, block.block.block_x, block.block.block_y)
        if key in self.items:
            self.items.move_to_end(key)
            return self.items[key]
        value = make()
        self.items[key] = value
        while len(self.items) > self.size:
            self.items.popitem(last=False)
        return value


class M2TRetrieval(BaseLocalizer):
    """Match-to-tile by descriptor similarity: the centre of the most similar tile."""

    name = "m2t-retrieval"
    has_heading = False
    uses_images = True
    uses_truth = False

    def __init__(self) -> None:
        self._cache = _BlockCache()

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        tiles = block.tiles
        if tiles is None:
            raise ParameterError("m2t-retrieval needs the block's tiles")
        refs: list[_Descriptor] = self._cache.get(block, lambda: [describe(t) for t in tiles])
        q = describe(query_bgr)
        dists = [descriptor_distance(q, r) for r in refs]
        k = int(np.argmin(dists))
        sx, sy = P_SLOT_OFFSETS[k]
        half_tile = block.tile_size / 2 / block.norm_unit
        return Prediction(
            sx * half_tile, sy * half_tile, extra={"slot": k + 1, "score": float(dists[k])}
        )


class FeatureMatching(BaseLocalizer):
    """SIFT + ratio test + RANSAC similarity between the query and the 2x2 tile mosaic."""

    name = "feature-matching"
    has_heading = True
    uses_images = True
    uses_truth = False

    def __init__(
        self,
        ratio: float = 0.75,
        min_inliers: int = 10,
        ransac_px: float = 3.0,
        max_scale_change: float = 0.25,
        nfeatures: int = 0,
    ) -> None:
        self.ratio = float(ratio)
        self.min_inliers = int(min_inliers)
        self.ransac_px = float(ransac_px)
        self.max_scale_change = float(max_scale_change)
        self.sift = cv2.SIFT.create(nfeatures=int(nfeatures))
        self.matcher = cv2.BFMatcher(cv2.NORM_L2)
        self._cache = _BlockCache()

    def _features(self, image_bgr: ImageBGR) -> tuple[Any, Any]:
        gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
        kp, des = self.sift.detectAndCompute(gray, None)
        return kp, des

    def _fail(self, n_matches: int, n_inliers: int) -> Prediction:
        extra = {"failed": True, "n_matches": n_matches, "n_inliers": n_inliers}
        return Prediction(0.0, 0.0, extra=extra)

    def predict(self, query_bgr: ImageBGR, block: BlockContext) -> Prediction:
        kp_m, des_m = self._cache.get(block, lambda: self._features(block.mosaic))
        kp_q, des_q = self._features(query_bgr)
        if des_q is None or des_m is None or len(kp_q) < 2 or len(kp_m) < 2:
            return self._fail(0, 0)
        pairs = self.matcher.knnMatch(des_q, des_m, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.ratio * p[1].distance]
        if len(good) < max(self.min_inliers, 3):
            return self._fail(len(good), 0)
        src = np.array([kp_q[g.queryIdx].pt for g in good], dtype=np.float32)
        dst = np.array([kp_m[g.trainIdx].pt for g in good], dtype=np.float32)
        m, inliers = cv2.estimateAffinePartial2D(
            src, dst, method=cv2.RANSAC, ransacReprojThreshold=self.ransac_px, maxIters=2000
        )
        n_in = int(inliers.sum()) if inliers is not None else 0
        if m is None or n_in < self.min_inliers:
            return self._fail(len(good), n_in)
        scale = math.hypot(m[0, 0], m[1, 0])
        if abs(scale - 1.0) > self.max_scale_change:
            return self._fail(len(good), n_in)
        h, w = query_bgr.shape[:2]
        # OpenCV puts pixel centres on integers: continuous coordinate = index + 0.5.
        cx, cy = m @ np.array([w / 2 - 0.5, h / 2 - 0.5, 1.0]) + 0.5
        up = m[:, :2] @ np.array([0.0, -1.0])  # the query's "up" in the mosaic (image frame)
        heading = math.degrees(math.atan2(up[0], -up[1])) % 360.0
        ox, oy = block.origin
        x, y = block.to_norm(ox + float(cx), oy + float(cy))
        c, s = heading_to_vector(heading)
        return Prediction(
            x, y, c, s, extra={"failed": False, "n_matches": len(good), "n_inliers": n_in}
        )


register_localizer("m2t-oracle", M2TOracle)
register_localizer("m2t-retrieval", M2TRetrieval)
register_localizer("feature-matching", FeatureMatching)
register_localizer("oracle+noise", OracleNoise)


# ----------------------------------------------------------------------------- runner
@dataclass(frozen=True)
class RunStats:
    """How a localizer ran over a set of samples."""

    n: int
    seconds: float
    predict_seconds: float
    failures: int | None

    @property
    def queries_per_second(self) -> float:
        """Samples per second, image loading included."""
        return self.n / self.seconds if self.seconds > 0 else math.inf


def subsample(rows: pd.DataFrame, limit: int | None) -> pd.DataFrame:
    """At most ``limit`` rows, evenly spaced over the table (deterministic)."""
    if limit is None or limit >= len(rows):
        return rows
    if limit < 1:
        raise ParameterError(f"--limit is {limit}", "give at least 1")
    idx = np.unique(np.linspace(0, len(rows) - 1, limit).round().astype(int))
    return rows.iloc[idx]


def predict_rows(
    localizer: Localizer,
    ds: EvalDataset,
    rows: pd.DataFrame,
    progress: Progress = NULL_PROGRESS,
    *,
    view: str = "sat",
) -> tuple[pd.DataFrame, RunStats]:
    """Run a localizer on metadata rows (grouped by block); return predictions and stats.

    The query image is the row's satellite-view patch (``target_path``) or, with
    ``view="uav"``, its UAV view (``uav_path``; select the rows with
    :meth:`EvalDataset.queries`).
    """
    column = query_column(view)
    progress.start(localizer.name, len(rows))
    t0 = time.perf_counter()
    spent = 0.0
    ids: list[str] = []
    preds: list[Prediction] = []
    for key, group in rows.groupby(["city_id", "block_x", "block_y"], sort=True):
        cid, bx, by = cast(tuple[str, int, int], key)
        ctx = ds.block_context(
            str(cid), BlockIndex(int(bx), int(by)), with_tiles=localizer.uses_images
        )
        queries = [
            read_image(ds.root / str(t)) if localizer.uses_images else NO_IMAGE
            for t in group[column]
        ]
        blocks: list[BlockContext] = [ctx] * len(group)
        if localizer.uses_truth:
            us, vs = group["u"].to_numpy(float), group["v"].to_numpy(float)
            hs = group["heading_deg"].to_numpy(float)
            blocks = [
                replace(ctx, truth=Pose(float(u), float(v), float(h)))
                for u, v, h in zip(us, vs, hs, strict=True)
            ]
        t1 = time.perf_counter()
        preds.extend(localizer.predict_batch(queries, blocks))
        spent += time.perf_counter() - t1
        ids.extend(group["sample_id"].astype(str))
        progress.advance(len(group))
    df = predictions_frame(ids, preds)
    failures = int(df["failed"].fillna(False).astype(bool).sum()) if "failed" in df else None
    stats = RunStats(len(df), time.perf_counter() - t0, spent, failures)
    return df, stats


def run_baseline(
    name: str,
    ds: EvalDataset,
    split: str = "test",
    *,
    limit: int | None = None,
    params: dict[str, Any] | None = None,
    progress: Progress = NULL_PROGRESS,
    view: str = "sat",
) -> tuple[pd.DataFrame, RunStats]:
    """Predictions of a registered localizer on a split (optionally an even subsample) with
    the view's query images (``uav``: only the samples that have a UAV view)."""
    localizer = make_localizer(name, for_dataset=ds.root, **(params or {}))
    rows = subsample(ds.queries(split, view)[0], limit)
    return predict_rows(localizer, ds, rows, progress, view=view)
