"""UAV views (UVPs): a pinhole camera with DSM parallax, rendering, ingestion, pose export."""

from __future__ import annotations

from bearing_data.uav.camera import FRAME, UavCamera
from bearing_data.uav.render import ViewParams, draw_view_params, ground_height, render_view
from bearing_data.uav.surface import Surface

__all__ = [
    "FRAME",
    "Surface",
    "UavCamera",
    "ViewParams",
    "draw_view_params",
    "ground_height",
    "render_view",
]
