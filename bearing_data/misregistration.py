"""Residual misregistration between a city's image and its query image (``score``).

A city with a second epoch (recipe key ``query:``) has two images on one grid; any shift
between them (orthorectification, a different DSM, a poor georeference) is label noise for
every query patch: the patch is cut at the pose's pixel, but its content sits elsewhere.
Per block, the block's area (its 2x2 tiles, 512 px at the default tile size) of both images
is read in grey, windowed with a Hanning window and phase-correlated
(``cv2.phaseCorrelate``): the peak gives the sub-pixel shift of the query's content
relative to the image, ``(dx_px, dy_px)`` in the image frame (x right, y down), and its
height the response (about 1 for one clean translation, near 0 when the two do not match).
The shift in metres is the pixel shift times the city's ground sampling distance.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.dataset import city_ids, load_dataset_city, read_city_record
from bearing_data.geometry import GridSpec
from bearing_data.progress import NULL_PROGRESS, Progress

__all__ = [
    "MISREGISTRATION_COLUMNS",
    "MISREGISTRATION_DEFINITION",
    "block_shift",
    "misregistration_summary",
    "misregistration_table",
]

#: Columns of ``misregistration.csv`` (schemas/misregistration.schema.json), in order.
MISREGISTRATION_COLUMNS: tuple[str, ...] = (
    "block_id", "city_id", "block_x", "block_y",
    "dx_px", "dy_px", "dx_m", "dy_m", "shift_m", "response",
)  # fmt: skip
MISREGISTRATION_DEFINITION = (
    "per block, cv2.phaseCorrelate of the grey image and query over the block's 2x2 tiles, "
    "Hanning-windowed: the query's shift relative to the image (x right, y down), pixels x "
    "gsd_m = metres; response = the correlation peak"
)


def block_shift(
    image: NDArray[np.uint8], query: NDArray[np.uint8], window: NDArray[np.float64]
) -> tuple[float, float, float]:
    """(dx, dy, response): the shift of ``query``'s content relative to ``image`` (two grey
    arrays of the window's shape), by Hanning-windowed phase correlation."""
    (dx, dy), response = cv2.phaseCorrelate(
        image.astype(np.float64), query.astype(np.float64), window
    )
    return float(dx), float(dy), float(response)


def _grey(bgr: NDArray[np.uint8]) -> NDArray[np.uint8]:
    return np.asarray(cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2GRAY), np.uint8)


def _city_rows(root: Path, city_id: str, progress: Progress) -> list[dict[str, Any]]:
    city, record = load_dataset_city(root, city_id, with_dsm=False)
    assert city.query is not None
    g = record["grid"]
    grid = GridSpec(city.width, city.height, int(g["tile_size"]), int(g["stride_tiles"]),
                    float(g["sampling_half"]))  # fmt: skip
    gsd = float(record["gsd_m"])
    image, query = _grey(city.bgr), _grey(city.query.bgr)
    side = 2 * grid.tile_size
    window = np.asarray(cv2.createHanningWindow((side, side), cv2.CV_64F), np.float64)
    rows = []
    progress.start(f"misregistration {city_id}", len(grid.blocks()))
    for block in grid.blocks():
        box = grid.block_window(block).slices()
        dx, dy, response = block_shift(image[box], query[box], window)
        rows.append({
            "block_id": block.name(city_id), "city_id": city_id,
            "block_x": block.block_x, "block_y": block.block_y,
            "dx_px": dx, "dy_px": dy, "dx_m": dx * gsd, "dy_m": dy * gsd,
            "shift_m": float(np.hypot(dx, dy)) * gsd, "response": response,
        })  # fmt: skip
        progress.advance(1)
    return rows


def misregistration_table(root: Path, progress: Progress | None = None) -> pd.DataFrame | None:
    """The per-block table of every city of the dataset that has a query image, in city and
    block order; None when no city has one."""
    progress = progress or NULL_PROGRESS
    rows: list[dict[str, Any]] = []
    with_query = [c for c in city_ids(root) if read_city_record(root, c).get("query")]
    if not with_query:
        return None
    for cid in with_query:
        rows.extend(_city_rows(root, cid, progress))
    table = pd.DataFrame(rows, columns=list(MISREGISTRATION_COLUMNS))
    return table.sort_values(["city_id", "block_y", "block_x"], kind="stable").reset_index(
        drop=True
    )


def _stats(shift: pd.Series, response: pd.Series) -> dict[str, float]:
    return {
        "blocks": len(shift),
        "median_m": float(shift.median()),
        "p95_m": float(shift.quantile(0.95)),
        "max_m": float(shift.max()),
        "median_response": float(response.median()),
    }


def misregistration_summary(table: pd.DataFrame) -> tuple[dict[str, Any], pd.DataFrame]:
    """The shift's median, 95th percentile and maximum (metres) over every block, and the
    same per city (a table)."""
    overall = _stats(table["shift_m"], table["response"])
    per_city = pd.DataFrame(
        [{"city_id": cid, **_stats(part["shift_m"], part["response"])}
         for cid, part in table.groupby("city_id", sort=True)]
    )  # fmt: skip
    return overall, per_city
