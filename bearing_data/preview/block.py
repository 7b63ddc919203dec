"""Contact sheets: a block's four tiles with poses drawn as rotated squares and heading arrows,
beside the satellite-view patches of those poses."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data import layout
from bearing_data.dataset import read_city_record
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import BlockIndex, patch_corners
from bearing_data.io.codecs import read_image
from bearing_data.io.tables import read_table
from bearing_data.preview.sheet import write_sheet

__all__ = [
    "block_contact_sheet",
    "weather_contact_sheet",
    "write_contact_sheet",
    "write_weather_sheet",
]

_COLOURS = [  # RGB, readable on imagery
    (255, 64, 64), (64, 200, 255), (255, 220, 0), (200, 64, 255), (64, 255, 120), (255, 140, 0),
    (255, 255, 255), (0, 120, 255),
]  # fmt: skip


def block_contact_sheet(
    dataset: Path, city_id: str | None, block: BlockIndex, n_poses: int = 6
) -> NDArray[np.uint8]:
    """RGB contact sheet of one block: tile mosaic with poses (left), their patches (right)."""
    if n_poses < 1:
        raise ParameterError(f"--poses is {n_poses}", "show at least one pose")
    meta = read_table(dataset / layout.METADATA)
    if city_id is None:
        city_id = str(sorted(meta["city_id"].astype(str).unique())[0])
    rows: pd.DataFrame = meta[
        (meta["city_id"].astype(str) == city_id)
        & (meta["block_x"] == block.block_x)
        & (meta["block_y"] == block.block_y)
    ]
    if rows.empty:
        raise DatasetError(
            f"dataset has no samples in city '{city_id}' block ({block.block_x}, {block.block_y})",
            "check --city and --block (block_x,block_y) against blocks.csv",
        )
    record = read_city_record(dataset, city_id)
    t = int(record["grid"]["tile_size"])
    first = rows.iloc[0]
    tiles = [read_image(dataset / str(first[f"p{k}_path"]), rgb=True) for k in range(1, 5)]
    mosaic = np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:])])
    scale = 2  # drawn at 2x so thin outlines stay visible
    canvas = np.ascontiguousarray(
        cv2.resize(mosaic, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST),
        dtype=np.uint8,
    )
    stride = int(record["grid"]["stride_tiles"])
    x0, y0 = block.block_x * stride * t, block.block_y * stride * t  # block's top-left, city px
    half = float(record["grid"]["sampling_half"])
    c = t - half
    area = np.array([[c, c], [t + half, c], [t + half, t + half], [c, t + half]]) * scale
    cv2.polylines(canvas, [area.astype(np.int32)], True, (0, 255, 0), 2, cv2.LINE_AA)
    cv2.line(canvas, (t * scale, 0), (t * scale, 2 * t * scale), (255, 255, 255), 1)
    cv2.line(canvas, (0, t * scale), (2 * t * scale, t * scale), (255, 255, 255), 1)

    shown = rows.head(n_poses)
    size = int(shown.iloc[0]["patch_size"])
    n_rows = max(1, round(math.sqrt(len(shown))))
    cols = math.ceil(len(shown) / n_rows)
    # Patches at the mosaic's ground scale, shrunk only when the rows would not fit beside it.
    thumb = min(size * scale, canvas.shape[0] // n_rows)
    patches = []
    for i, (_, r) in enumerate(shown.iterrows()):
        colour = _COLOURS[i % len(_COLOURS)]
        u, v, h = float(r["u"]) - x0, float(r["v"]) - y0, float(r["heading_deg"])
        poly = (patch_corners(u, v, size, h) * scale).astype(np.int32)
        cv2.polylines(canvas, [poly], True, colour, 2, cv2.LINE_AA)
        tip = np.array([u + np.sin(np.deg2rad(h)) * size / 2, v - np.cos(np.deg2rad(h)) * size / 2])
        cv2.arrowedLine(
            canvas,
            (int(u * scale), int(v * scale)),
            (int(tip[0] * scale), int(tip[1] * scale)),
            colour,
            3,
            cv2.LINE_AA,
            tipLength=0.15,
        )
        cv2.putText(canvas, str(i), (int(u * scale) + 6, int(v * scale) - 6),
                    cv2.FONT_HERSHEY_SIMPLEX, 1.0, colour, 2, cv2.LINE_AA)  # fmt: skip
        patch = cv2.resize(read_image(dataset / str(r["sat_path"]), rgb=True), (thumb, thumb))
        cv2.rectangle(patch, (0, 0), (thumb - 1, thumb - 1), colour, 4)
        cv2.putText(patch, f"{i}  {h:.0f} deg", (10, 34), cv2.FONT_HERSHEY_SIMPLEX, 1.0,
                    colour, 2, cv2.LINE_AA)  # fmt: skip
        patches.append(patch)
    while len(patches) % cols:
        patches.append(np.zeros_like(patches[0]))
    grid_rows = [np.hstack(patches[i : i + cols]) for i in range(0, len(patches), cols)]
    right = np.asarray(np.vstack(grid_rows), dtype=np.uint8)
    height = max(canvas.shape[0], right.shape[0])
    gap = np.full((height, 16, 3), 255, np.uint8)
    return np.ascontiguousarray(np.hstack([_pad_to(canvas, height), gap, _pad_to(right, height)]))


def _pad_to(img: NDArray[np.uint8], height: int) -> NDArray[np.uint8]:
    """Pad an image with black rows at the bottom up to ``height``."""
    return np.pad(img, ((0, height - img.shape[0]), (0, 0), (0, 0)))


def write_contact_sheet(
    dataset: Path, out: Path, city_id: str | None, block: BlockIndex, n_poses: int = 6
) -> Path:
    """Write a block's contact sheet as PNG."""
    return write_sheet(
        out, "block.png", lambda: block_contact_sheet(dataset, city_id, block, n_poses)
    )


def weather_contact_sheet(
    dataset: Path, sample_id: str | None = None, seed: int | None = None
) -> NDArray[np.uint8]:
    """One row: a sample's satellite-view patch, then the same patch under each weather
    condition, labelled (default: the first sample; the dataset's augment seed)."""
    from bearing_data.augment import CONDITIONS, apply_weather, dataset_weather_seed
    from bearing_data.seeds import weather_seed

    meta = read_table(dataset / layout.METADATA)
    if sample_id is None:
        sample_id = str(meta["sample_id"].iloc[0])
    rows = meta[meta["sample_id"].astype(str) == sample_id]
    if rows.empty:
        raise DatasetError(f"dataset has no sample '{sample_id}'", "pick an id from metadata.csv")
    image = read_image(dataset / str(rows.iloc[0]["sat_path"]), rgb=True)
    s = weather_seed(dataset_weather_seed(dataset) if seed is None else seed, sample_id)
    panels = [("original", image), *((c, apply_weather(image, c, s)[0]) for c in CONDITIONS)]
    side = max(256, image.shape[0])
    labelled: list[NDArray[np.uint8]] = []
    for name, panel in panels:
        img = np.asarray(
            cv2.resize(panel, (side, side), interpolation=cv2.INTER_NEAREST), dtype=np.uint8
        )
        bar = np.full((36, side, 3), 32, np.uint8)
        cv2.putText(bar, name, (8, 26), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2,
                    cv2.LINE_AA)  # fmt: skip
        labelled.append(np.vstack([bar, img]))
        labelled.append(np.full((side + 36, 8, 3), 255, np.uint8))
    return np.ascontiguousarray(np.hstack(labelled[:-1]))


def write_weather_sheet(
    dataset: Path, out: Path, sample_id: str | None = None, seed: int | None = None
) -> Path:
    """Write a sample's weather contact sheet as PNG."""
    return write_sheet(out, "weather.png", lambda: weather_contact_sheet(dataset, sample_id, seed))
