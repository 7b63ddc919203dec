"""Weather augmentation throughput at 256 px, one process on one core: images/s.

Run from the repository root: ``python benchmarks/augment_throughput.py [--images N]
[--repeat R] [--size S] [--dataset-samples M] [--cores C]``. The process is pinned to ``--cores``
CPUs (default 1) and OpenCV to one thread. Patches are cut from a synthetic city (the same
generator as the demo recipe). Prints, in one run:

1. per condition, ``apply_weather`` alone (RGB array in, array and parameters out) and the full
   per-image step of ``augment`` (JPEG decode, augment, JPEG encode);
2. fog side by side: albumentations' own ``RandomFog`` and bearing-data's, on the same images
   with the same seeds, and how many of the outputs are the same bytes;
3. unless ``--dataset-samples 0``: ``augment_dataset``, paper protocol, one worker, on a freshly
   built dataset (images decoded, augmented, encoded and written; metadata.csv, every
   per-sample JSON and the manifest rewritten), its rate and a profile of where its CPU time
   goes, one line per stage.

Rates are best-of-``--repeat`` wall-clock figures; ``cpu/wall`` below 1 says the process waited
for a CPU (a shared machine), and the end-to-end run also gives its rate per CPU second.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bearing_data.augment import (
    CONDITIONS,
    apply_weather,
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


def rate(fn: Callable[[Any, int], object], items: list[Any], repeat: int) -> tuple[float, float]:
    """Best-of-``repeat`` items per second of ``fn`` over ``items``: per wall-clock second and
    per CPU second of this process (the second hardly moves when other jobs share the CPU)."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for i, item in enumerate(items):
            fn(item, i)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        LOAD.append(cpu / wall)
        best, best_cpu = min(best, wall), min(best_cpu, cpu)
    return len(items) / best, len(items) / best_cpu


class StageProfile:
    """Exclusive CPU seconds per stage of an ``augment_dataset`` run (thread CPU time, so the
    stage writer's thread is counted apart; nested stages are not counted twice)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._local = threading.local()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        stack: list[float] = self._local.__dict__.setdefault("stack", [])
        stack.append(0.0)
        t0 = time.thread_time()
        try:
            yield
        finally:
            spent = time.thread_time() - t0
            children = stack.pop()
            self.seconds[name] += spent - children
            if stack:
                stack[-1] += spent

    def wrap(self, owner: Any, attr: str, name: str | Callable[..., str]) -> Callable[[], None]:
        """Time every call of ``owner.attr`` as stage ``name`` (or ``name(*args)``); returns
        the undo."""
        original = getattr(owner, attr)

        def timed(*args: Any, **kwargs: Any) -> Any:
            with self.stage(name(*args) if callable(name) else name):
                return original(*args, **kwargs)

        setattr(owner, attr, timed)
        return lambda: setattr(owner, attr, original)


def profiled_augment(root: Path) -> tuple[Any, float, float, dict[str, float]]:
    """``augment_dataset`` (paper protocol, one worker) with its stages timed: the report,
    wall and CPU seconds, CPU seconds per stage."""
    from bearing_data.augment import dataset as ds
    from bearing_data.io.staging import Stage

    prof = StageProfile()
    undo = [
        prof.wrap(ds, "read_image", "decode (read + JPEG decode)"),
        prof.wrap(ds, "apply_weather", lambda image, condition, seed: f"augment: {condition}"),
        prof.wrap(ds, "encode_image", "encode (JPEG)"),
        prof.wrap(ds, "read_sample_json", "sample JSON: read + parse"),
        prof.wrap(ds, "update_sample_json", "sample JSON: update + serialise"),
        prof.wrap(ds, "table_to_csv", "metadata.csv"),
        prof.wrap(ds, "read_table", "metadata.csv"),
        prof.wrap(ds, "update_manifest", "manifest"),
        prof.wrap(ds, "read_manifest", "manifest"),
        prof.wrap(ds, "dataset_files", "path checks (dataset_files)"),
        prof.wrap(Stage, "_write_batch", "file writes + hashes"),
        prof.wrap(Stage, "write_bytes", "file writes + hashes"),
        prof.wrap(Stage, "commit", "commit (files moved into place)"),
    ]
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        with prof.stage("other (tasks, tables, bookkeeping)"):
            report = ds.augment_dataset(root, split="all", workers=1)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        for u in undo:
            u()
    return report, wall, cpu, dict(prof.seconds)


def fog_side_by_side(alb: Any, imgs: list[np.ndarray], repeat: int) -> None:
    """albumentations' RandomFog against bearing-data's, same images and seeds, bytes compared."""
    from bearing_data.augment import SPECS, build_transform

    spec = SPECS["fog"].transforms[0]
    size = imgs[0].shape[0]
    stock = alb.Compose([alb.RandomFog(**spec.kwargs, p=1.0)], seed=0)
    ours = alb.Compose([build_transform(spec, size)], seed=0)

    def run(pipeline: Any) -> Callable[[np.ndarray, int], np.ndarray]:
        def fn(im: np.ndarray, i: int) -> np.ndarray:
            pipeline.transforms[0].set_random_seed(weather_seed(0, f"fog{i}"))
            return np.asarray(pipeline(image=im)["image"])

        return fn

    n = min(len(imgs), 40)
    stock_rate, stock_cpu = rate(run(stock), imgs[:n], 1)
    ours_rate, ours_cpu = rate(run(ours), imgs, repeat)
    same = sum(
        run(stock)(im, i).tobytes() == run(ours)(im, i).tobytes() for i, im in enumerate(imgs[:n])
    )
    print(
        f"fog, same images and seeds: albumentations RandomFog {stock_rate:.1f} /s "
        f"({stock_cpu:.1f} per CPU s), bearing-data {ours_rate:.0f} /s ({ours_cpu:.0f} per CPU s)"
        f": {ours_cpu / stock_cpu:.0f}x per CPU s; same bytes {same}/{n}"
    )


def end_to_end(samples: int, size: int) -> None:
    """``augment_dataset`` on a freshly built dataset: its rate and per-stage profile."""
    from bearing_data.build import build
    from bearing_data.recipes import parse_recipe

    per_block = max(1, round(samples / 49))
    recipe = parse_recipe(
        {
            "name": "bench",
            "seed": 42,
            "sampling": {"per_block": per_block, "patch_size": size},
            "cities": [{"id": "bm01", "synthetic": {"seed": 1, "size": 2048}}],
        },
        Path.cwd(),
    )
    with tempfile.TemporaryDirectory() as tmp:
        built = Path(tmp) / "built"
        build(recipe, built)
        root = Path(tmp) / "ds"  # a fresh copy: not a re-run
        shutil.copytree(built, root)
        report, wall, cpu, stages = profiled_augment(root)
    print(
        f"augment_dataset, paper protocol on {49 * per_block} samples, 1 worker: "
        f"{report.images} images in {wall:.2f} s = {report.images / wall:.0f} images/s "
        f"({report.images / cpu:.0f} per CPU second; cpu/wall {cpu / wall:.2f})"
    )
    total = sum(stages.values())
    print(f"  profile (CPU s of {cpu:.2f}; ms per image; share):")
    for name, sec in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"  {name:<44}{sec:>7.2f} s {1e3 * sec / report.images:>7.3f} ms {sec / total:>6.1%}")


def main() -> None:
    """Print the throughput table, the fog comparison and the end-to-end run."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--images", type=int, default=200, help="patches per condition")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (best is kept)")
    parser.add_argument("--size", type=int, default=256, help="patch side in pixels")
    parser.add_argument(
        "--dataset-samples", type=int, default=2000, help="samples of the end-to-end run (0: skip)"
    )
    parser.add_argument("--cores", type=int, default=1, help="CPUs the process may use")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[: args.cores])
    cv2.setNumThreads(1)
    alb = import_albumentations()
    imgs = patches(args.images, args.size)
    jpegs = [encode_image(im, "jpg", 95) for im in imgs]
    for c in CONDITIONS:  # warm-up: pipelines built, caches filled
        apply_weather(imgs[0], c, 0)

    print(
        f"albumentations {alb.__version__}, {args.size} px, {args.images} images, one process, "
        f"{args.cores} core(s), OpenCV threads {cv2.getNumThreads()}"
    )
    print("images/s per wall-clock second (per CPU second)")
    print(f"{'condition':<14}{'apply_weather':>20}{'decode+augment+encode':>28}")
    per_image: list[float] = []
    per_image_cpu: list[float] = []
    for c in CONDITIONS:

        def aug(im: np.ndarray, i: int, c: str = c) -> None:
            apply_weather(im, c, weather_seed(0, f"s{i}"))

        def full(data: bytes, i: int, c: str = c) -> None:
            rgb = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR_RGB)
            out, _ = apply_weather(rgb, c, weather_seed(0, f"s{i}"))
            encode_image(out, "jpg", 95)

        a, a_cpu = rate(aug, list(imgs), args.repeat)
        f, f_cpu = rate(full, list(jpegs), args.repeat)
        per_image.append(1 / f)
        per_image_cpu.append(1 / f_cpu)
        print(f"{c:<14}{a:>8.0f} /s ({a_cpu:>5.0f}){f:>14.0f} /s ({f_cpu:>5.0f})")
    mix, mix_cpu = 1 / statistics.mean(per_image), 1 / statistics.mean(per_image_cpu)
    print(f"{'paper mix':<34}{mix:>8.0f} /s ({mix_cpu:>5.0f})  (equal shares of the four)")
    fog_side_by_side(alb, imgs, args.repeat)
    print(f"cpu/wall of the timed runs: median {statistics.median(LOAD):.2f} (1.00 = unloaded)")
    if args.dataset_samples:
        end_to_end(args.dataset_samples, args.size)


if __name__ == "__main__":
    main()
