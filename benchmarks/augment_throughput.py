"""Weather augmentation throughput at 256 px, one process: images/s per condition.

Run from the repository root: ``python benchmarks/augment_throughput.py [--images N]
[--repeat R] [--size S] [--dataset-samples M]``. Patches are cut from a synthetic city (the
same generator as the demo recipe). Prints, per condition: ``apply_weather`` alone (RGB array
in, array and parameters out) and the full per-image step of ``augment`` (JPEG decode,
augment, JPEG encode); then albumentations' own RandomFog against the bounding-box fog
bearing-data uses (same bytes); then, unless ``--dataset-samples 0``, an end-to-end
``augment_dataset`` paper-protocol run on a freshly built dataset (images written, metadata,
per-sample JSON and manifest updated).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from bearing_data.augment import (
    CONDITIONS,
    apply_weather,
    augment_dataset,
    import_albumentations,
)
from bearing_data.io.codecs import encode_image
from bearing_data.seeds import weather_seed


def patches(n: int, size: int) -> list[np.ndarray]:
    """``n`` RGB patches of ``size`` px from a synthetic 2048 px city."""
    from bearing_data.sources.synth.io import synthetic_city

    city = synthetic_city("bm01", seed=1, size=2048)
    rgb = cv2.cvtColor(city.bgr, cv2.COLOR_BGR2RGB)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        y, x = rng.integers(0, 2048 - size, 2)
        out.append(np.ascontiguousarray(rgb[y : y + size, x : x + size]))
    return out


LOAD: list[float] = []  # cpu/wall of every timed run


def rate(fn: object, items: list[object], repeat: int) -> float:
    """Best-of-``repeat`` items per second of ``fn`` over ``items``."""
    best = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for i, item in enumerate(items):
            fn(item, i)  # type: ignore[operator]
        wall = time.perf_counter() - t0
        LOAD.append((time.process_time() - c0) / wall)
        best = min(best, wall)
    return len(items) / best


def main() -> None:
    """Print the throughput table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=200, help="patches per condition")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (best is kept)")
    parser.add_argument("--size", type=int, default=256, help="patch side in pixels")
    parser.add_argument(
        "--dataset-samples", type=int, default=2000, help="samples of the end-to-end run (0: skip)"
    )
    args = parser.parse_args()
    alb = import_albumentations()
    imgs = patches(args.images, args.size)
    jpegs = [encode_image(im, "jpg", 95) for im in imgs]
    for c in CONDITIONS:  # warm-up: pipelines built, caches filled
        apply_weather(imgs[0], c, 0)

    print(f"albumentations {alb.__version__}, {args.size} px, {args.images} images, one process")
    print(f"{'condition':<14}{'apply_weather':>16}{'decode+augment+encode':>26}")
    per_image: list[float] = []
    for c in CONDITIONS:

        def aug(im: np.ndarray, i: int, c: str = c) -> None:
            apply_weather(im, c, weather_seed(0, f"s{i}"))

        def full(data: bytes, i: int, c: str = c) -> None:
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            out, _ = apply_weather(rgb, c, weather_seed(0, f"s{i}"))
            encode_image(out, "jpg", 95)

        a = rate(aug, list(imgs), args.repeat)
        f = rate(full, list(jpegs), args.repeat)
        per_image.append(1 / f)
        print(f"{c:<14}{a:>12.0f} /s{f:>22.0f} /s")
    mean_rate = 1 / statistics.mean(per_image)
    print(f"{'paper mix':<14}{'':>16}{mean_rate:>22.0f} /s  (equal shares of the four)")

    kwargs = {"fog_coef_range": (0.3, 0.6), "alpha_coef": 0.1, "p": 1.0}
    stock = alb.Compose([alb.RandomFog(**kwargs)], seed=0)
    stock_rate = rate(lambda im, i: stock(image=im), list(imgs[:50]), args.repeat)
    local_rate = rate(lambda im, i: apply_weather(im, "fog", i), list(imgs[:50]), args.repeat)
    print(
        f"fog: albumentations RandomFog {stock_rate:.0f} /s, bearing-data bounding-box fog "
        f"{local_rate:.0f} /s ({local_rate / stock_rate:.1f}x, same bytes)"
    )
    print(f"cpu/wall of the timed runs: median {statistics.median(LOAD):.2f} (1.00 = unloaded)")

    if args.dataset_samples:
        from bearing_data.build import build
        from bearing_data.recipes import parse_recipe

        per_block = max(1, round(args.dataset_samples / 49))
        recipe = parse_recipe(
            {
                "name": "bench",
                "seed": 42,
                "sampling": {"per_block": per_block, "patch_size": args.size},
                "cities": [{"id": "bm01", "synthetic": {"seed": 1, "size": 2048}}],
            },
            Path.cwd(),
        )
        with tempfile.TemporaryDirectory() as tmp:
            built = Path(tmp) / "built"
            build(recipe, built)
            for workers in (1, 2):
                root = Path(tmp) / f"ds{workers}"  # a fresh copy each: not a re-run
                shutil.copytree(built, root)
                report = augment_dataset(root, split="all", workers=workers)
                print(
                    f"augment_dataset, paper protocol on {49 * per_block} samples, "
                    f"{workers} worker(s): {report.images} images in {report.seconds:.1f} s "
                    f"({report.images / report.seconds:.0f} images/s, with metadata, JSON, "
                    "manifest)"
                )


if __name__ == "__main__":
    main()
