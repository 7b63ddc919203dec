"""A second epoch of a synthetic city: the same layout and objects on another date.

:func:`generate_query_epoch` re-derives the city's layout and objects from its seed (a small
share of the synthesis: the render dominates), applies the ground changes of the spec
(buildings removed, added, recoloured; cars moved; boats), the season and the sun, renders
with the city's own render stream (so textures agree wherever the ground did not change), and
records the result through the spec's sensor. ``gap: 0`` is the reference image byte for byte.

The change mask marks where the ground changed: the footprints of removed, added and
recoloured buildings, of moved cars (old and new place) and boats, and the tree crowns and
cars rooted on a changed building's footprint. Global changes are not in it: the sun (cast
shadows, roof shading), the season (vegetation colour, leaf-off crowns) and the sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bearing_data.seeds import query_epoch_stream

from ._changes import change_mask, edit_scene
from ._compose import Look, render
from ._layout import build_layout
from ._placement import place_objects
from ._sensor import apply_sensor
from .city import city_frame
from .epoch_spec import QueryEpochSpec, resolve_params

__all__ = ["QueryEpoch", "generate_query_epoch"]


@dataclass(frozen=True)
class QueryEpoch:
    """A query epoch of a synthetic city, on the city's own pixel grid."""

    rgb: NDArray[np.uint8]  # (H, W, 3) what the query sensor recorded, RGB order
    dsm: NDArray[np.float32]  # (H, W) the epoch's surface heights (m): its own buildings
    change_mask: NDArray[np.bool_]  # (H, W) where the ground changed (module docstring)
    params: dict[str, Any]  # every drawn value, JSON-ready


def generate_query_epoch(
    size: int = 4096,
    gsd: float = 0.25,
    seed: int = 0,
    spec: QueryEpochSpec | None = None,
    *,
    height: int | None = None,
) -> QueryEpoch:
    """The query epoch of ``generate_city(size, gsd, seed, height=height)`` under ``spec``
    (None: ``QueryEpochSpec()``, the default gap). Raises ValueError for the arguments
    ``generate_city`` refuses; a bad spec is refused when it is made (ParameterError)."""
    spec = QueryEpochSpec() if spec is None else spec
    frame = city_frame(size, gsd, seed, height)
    layout_seq, objects_seq, render_seq = np.random.SeedSequence(seed).spawn(3)
    layout = build_layout(np.random.default_rng(layout_seq), frame)
    scene = place_objects(np.random.default_rng(objects_seq), layout)

    ref_az, ref_el = math.degrees(layout.sun_azimuth), math.degrees(layout.sun_elevation)
    resolved = resolve_params(spec, ref_az, ref_el, seed)
    params = resolved.to_dict()
    edit = edit_scene(layout, scene, params, seed)
    sun = layout
    if (resolved.sun_azimuth_deg, resolved.sun_elevation_deg) != (ref_az, ref_el):
        sun = replace(
            layout,
            sun_azimuth=math.radians(resolved.sun_azimuth_deg),
            sun_elevation=math.radians(resolved.sun_elevation_deg),
        )
    look = Look(season=resolved.season, texture=resolved.texture, boats=edit.boats)
    rgb, dsm = render(np.random.default_rng(render_seq), sun, edit.scene, look)
    rgb = apply_sensor(rgb, params, np.random.default_rng(query_epoch_stream(seed, "noise")))
    mask = change_mask(layout, scene, edit)
    record: dict[str, Any] = {
        "seed": seed,
        **params,
        "explicit": sorted(spec.explicit()),
        "reference_sun_azimuth_deg": ref_az,
        "reference_sun_elevation_deg": ref_el,
        **{f"n_{k}": v for k, v in edit.counts.items()},
        "changed_fraction": float(mask.mean()),
    }
    return QueryEpoch(rgb=rgb, dsm=dsm, change_mask=mask, params=record)
