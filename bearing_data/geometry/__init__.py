"""Pixel geometry of tiles, blocks, poses and labels, as frozen values and pure functions.

Coordinates are continuous image coordinates: x to the right, y down, the top-left corner of the
top-left pixel at (0, 0), so pixel ``(col, row)`` covers ``[col, col+1) x [row, row+1)`` and its
centre is ``(col + 0.5, row + 0.5)``. A tile of size T at (row r, col c) covers
``[T*c, T*c+T) x [T*r, T*r+T)``; a block's centre is the corner its four tiles share.

Heading (``heading_deg``) is a compass bearing, clockwise from grid north (image up), in [0, 360).
The reference angle ``theta`` measures the same direction counter-clockwise:
``theta = (360 - heading) % 360``; the regression target is ``(cos theta, sin theta)``.
"""

from bearing_data.geometry.footprints import (
    OVERLAP_EPS,
    Footprints,
    footprint_iou,
    footprint_ious,
    intersection_area,
    overlaps_any,
    patch_affine,
    patch_corners,
    squares_overlap,
)
from bearing_data.geometry.grid import (
    P_SLOT_OFFSETS,
    BlockIndex,
    GridSpec,
    TileIndex,
    Window,
)
from bearing_data.geometry.labels import (
    angle_difference,
    heading_to_theta,
    heading_to_vector,
    normalize_offset,
    theta_to_heading,
    to_uccs,
    vector_to_heading,
    wrap_degrees,
)

__all__ = [
    "OVERLAP_EPS",
    "P_SLOT_OFFSETS",
    "BlockIndex",
    "Footprints",
    "GridSpec",
    "TileIndex",
    "Window",
    "angle_difference",
    "footprint_iou",
    "footprint_ious",
    "heading_to_theta",
    "heading_to_vector",
    "intersection_area",
    "normalize_offset",
    "overlaps_any",
    "patch_affine",
    "patch_corners",
    "squares_overlap",
    "theta_to_heading",
    "to_uccs",
    "vector_to_heading",
    "wrap_degrees",
]
