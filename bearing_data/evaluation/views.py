"""Views at any pose for the navigation loop: the satellite-view crop, the crop of the city's
second epoch (``query``) or the rendered UAV view.

A :class:`ViewRenderer` returns the BGR image the UAV sees at a real pose of a city;
:func:`make_renderer` picks the one of a query view (``sat``, ``query`` or ``uav``). Any object
with the same ``render`` method can stand in (a plug-in renderer).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from bearing_data.build.rendering import extract_patch
from bearing_data.errors import DatasetError, ParameterError
from bearing_data.geometry import patch_corners
from bearing_data.io.manifest import read_manifest
from bearing_data.recipes import UavSpec
from bearing_data.seeds import view_seed
from bearing_data.uav import (
    Surface,
    UavCamera,
    ViewParams,
    draw_view_params,
    ground_height,
    render_view,
)
from bearing_data.uav.spec import dataset_spec

from .dataset import EvalDataset, query_column
from .localizer import ImageBGR

__all__ = [
    "QueryViewRenderer",
    "SatelliteViewRenderer",
    "UavViewRenderer",
    "ViewRenderer",
    "make_renderer",
]


class ViewRenderer(Protocol):
    """Renders the UAV's view (BGR) at a real pose of a city."""

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        """The view centred at (u, v) whose "up" points along the heading."""
        ...


class SatelliteViewRenderer:
    """The satellite-view crop at any pose (what the dataset's satellite samples are)."""

    def __init__(self, ds: EvalDataset, patch_size: int | None = None) -> None:
        self.ds = ds
        self.patch_size = patch_size

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        size = self.patch_size or self.ds.patch_size(city_id)
        return extract_patch(self.ds.city_image(city_id).bgr, u, v, heading_deg, size)


class QueryViewRenderer:
    """The crop of the city's second epoch (recipe key ``query:``) at any pose: what the
    samples' ``query_path`` patches are, cut like :class:`SatelliteViewRenderer` cuts the
    reference image."""

    def __init__(self, ds: EvalDataset, patch_size: int | None = None) -> None:
        self.ds = ds
        self.patch_size = patch_size

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        size = self.patch_size or self.ds.patch_size(city_id)
        return extract_patch(self.ds.query_image(city_id), u, v, heading_deg, size)


class UavViewRenderer:
    """The rendered UAV view (UVP) at any pose: bearing_data.uav's camera and ray caster.

    The camera is the dataset's: the recipe's ``uav`` settings (manifest, else the defaults:
    height, tilt range, photometric gap, haze, shadows), ``patch_size`` pixels with the nadir
    footprint of the satellite-view patch, looking forward along the heading at (u, v), the
    ground height from the DSM under the footprint. Per view, the nine values of
    :func:`~bearing_data.uav.draw_view_params` (tilt, photometric, shadow) are drawn from
    ``numpy.random.SeedSequence(seed, spawn_key=(city_key, 0x4E415600, u, v, heading))``
    (u, v, heading in hundredths of a pixel / degree): one draw per step, the same view for
    the same pose whatever the route, method or order. ``tilt_deg`` fixes the tilt instead of
    drawing it from the recipe's range. ``seed`` defaults to the recipe's seed. With the
    recipe's ``uav: {source: query}`` the views are ray-cast over the city's query epoch and its
    own DSM (else the city's), as the dataset's UAV views were, so navigation flies over the
    epoch the queries show.
    """

    def __init__(
        self,
        ds: EvalDataset,
        spec: UavSpec | None = None,
        *,
        tilt_deg: float | None = None,
        seed: int | None = None,
        patch_size: int | None = None,
    ) -> None:
        self.ds = ds
        self.spec = spec or dataset_spec(ds.root)
        self.tilt_deg = tilt_deg
        if seed is None:
            recipe = read_manifest(ds.root).get("recipe", {})
            seed = int(recipe.get("seed", 0) or 0)
        self.seed = seed
        self.patch_size = patch_size
        self._surfaces: dict[str, Surface | None] = {}

    def camera(self, city_id: str, u: float, v: float, heading_deg: float) -> UavCamera:
        """The camera of the view at a pose, with its drawn (or fixed) tilt."""
        return self._camera_and_params(city_id, u, v, heading_deg)[0]

    def _camera_and_params(
        self, city_id: str, u: float, v: float, heading_deg: float
    ) -> tuple[UavCamera, ViewParams]:
        size = self.patch_size or self.ds.patch_size(city_id)
        seq = view_seed(self.seed, city_id, u, v, heading_deg)
        params = draw_view_params(np.random.default_rng(seq), self.spec)
        if self.tilt_deg is not None:
            params = replace(params, tilt_deg=float(self.tilt_deg))
        _, dsm = self.surface(city_id)
        gsd = self.ds.city(city_id).gsd_m
        ground = ground_height(dsm, patch_corners(u, v, size, heading_deg))
        height = self.spec.height_for(size * gsd)
        cam = UavCamera(u, v, gsd, size, heading_deg, params.tilt_deg, height, ground)
        return cam, params

    def surface(self, city_id: str) -> tuple[ImageBGR, NDArray[np.float32] | None]:
        """The pixels (BGR) and DSM the views of a city are ray-cast over: the city's, or with
        ``source: query`` its query epoch's (its own DSM when it has one, else the city's)."""
        city = self.ds.city_image(city_id)
        if self.spec.source != "query":
            return city.bgr, city.dsm
        query = city.query
        if query is None:
            raise DatasetError(
                f"city '{city_id}' has no query epoch, but the dataset's UAV views are "
                "rendered from it (uav source: query)",
                "rebuild the city with query: files or synthetic.query",
            )
        return query.bgr, query.dsm if query.dsm is not None else city.dsm

    def render(self, city_id: str, u: float, v: float, heading_deg: float) -> ImageBGR:
        cam, params = self._camera_and_params(city_id, u, v, heading_deg)
        bgr, dsm = self.surface(city_id)
        if city_id not in self._surfaces:
            self._surfaces[city_id] = Surface.of(dsm) if dsm is not None else None
        return render_view(bgr, self._surfaces[city_id], cam, params, self.spec)


def make_renderer(
    ds: EvalDataset, view: str = "sat", *, tilt_deg: float | None = None, **kwargs: Any
) -> ViewRenderer:
    """The renderer of a query view: ``sat`` (:class:`SatelliteViewRenderer`), ``query``
    (:class:`QueryViewRenderer`) or ``uav``
    (:class:`UavViewRenderer` at ``tilt_deg``, if given; ``kwargs`` go to it). A fixed tilt
    needs the UAV view."""
    query_column(view)  # checks the name
    if tilt_deg is not None and view != "uav":
        raise ParameterError("--uav-tilt needs --view uav")
    if view == "uav":
        return UavViewRenderer(ds, tilt_deg=tilt_deg, **kwargs)
    if view == "query":
        ds.require_query()
        return QueryViewRenderer(ds)
    return SatelliteViewRenderer(ds)
