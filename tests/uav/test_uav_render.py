"""UAV views: the pinhole camera and DSM ray caster (bearing_data.uav.camera and .render).

Geometry is checked on inputs built here: a flat textured ground, and a single box building in
a DSM.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from bearing_data.build.rendering import extract_patch
from bearing_data.geometry import patch_corners
from bearing_data.recipes import UavSpec
from bearing_data.seeds import uav_seed
from bearing_data.uav import UavCamera, ViewParams, draw_view_params, render_view

Image = NDArray[np.uint8]

GSD = 0.25
HEIGHT = 204.5


def plain_view(tilt: float) -> ViewParams:
    return ViewParams(tilt, 1.0, 0.0, 1.0, 0.0, False, 0.0, 45.0, 0.0)


def textured(size: int, seed: int = 0, lo: int = 40, hi: int = 216) -> NDArray[np.uint8]:
    """Smooth random BGR texture plus fine detail (edges for the PSNR test to see)."""
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(lo, hi, (size // 16, size // 16, 3)).astype(np.float32)
    img = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
    img += cv2.GaussianBlur(rng.normal(0, 10, (size, size, 3)).astype(np.float32), (0, 0), 1.2)
    return np.ascontiguousarray(np.clip(img, lo, hi).astype(np.uint8))


def forward(heading_deg: float) -> NDArray[np.float64]:
    """Image-frame (x right, y down) unit vector of a compass heading."""
    h = math.radians(heading_deg)
    return np.array([math.sin(h), -math.cos(h)])


# ----------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("heading", [0.0, 37.5, 211.0])
def test_nadir_camera_over_flat_ground_is_the_satellite_patch(
    heading: float, plain: UavSpec, psnr: Callable[[Image, Image], float]
) -> None:
    img = textured(1024)
    u, v = 500.3, 520.7
    cam = UavCamera(u, v, GSD, 256, heading, 0.0, HEIGHT)
    sat = extract_patch(img, u, v, heading, 256)
    for dsm in (None, np.zeros((1024, 1024), np.float32)):
        uvp = render_view(img, dsm, cam, plain_view(0.0), plain)
        assert uvp.shape == (256, 256, 3)
        assert psnr(uvp[8:-8, 8:-8], sat[8:-8, 8:-8]) >= 35.0
    assert cam.fov_deg == pytest.approx(math.degrees(2 * math.atan(32 / HEIGHT)))
    assert np.allclose(cam.footprint_city(), patch_corners(u, v, 256, heading), atol=1e-9)


def _box_scene(
    h_m: float, half_px: int = 24, marker: bool = False
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.float64]]:
    """Dull ground, one box building (magenta roof) of height h_m centred at P; optionally a
    cyan strip on the ground just north of it."""
    img = textured(1024, seed=3, lo=60, hi=170)
    dsm = np.zeros((1024, 1024), np.float32)
    p = np.array([512.0, 540.0])
    r0, c0 = int(p[1]) - half_px, int(p[0]) - half_px
    dsm[r0 : r0 + 2 * half_px, c0 : c0 + 2 * half_px] = h_m
    img[r0 : r0 + 2 * half_px, c0 : c0 + 2 * half_px] = (255, 0, 255)  # BGR magenta
    img[int(p[1]) - 3 : int(p[1]) + 3, int(p[0]) - 3 : int(p[0]) + 3] = (0, 255, 255)  # yellow
    if marker:
        img[r0 - 20 : r0 - 4, c0 + 8 : c0 + 2 * half_px - 8] = (255, 255, 0)  # BGR cyan
    return img, dsm, p


def _roof_centroid(uvp: NDArray[np.uint8]) -> tuple[float, float, int]:
    """Centroid (continuous pixels) of the yellow mark at the roof's centre, and the number
    of magenta roof pixels."""
    b, g, r = (uvp[..., k].astype(int) for k in range(3))
    roof = (b > 200) & (r > 200) & (g < 80)
    ys, xs = np.nonzero((b < 60) & (g > 200) & (r > 200))  # the yellow mark
    return float(xs.mean() + 0.5), float(ys.mean() + 0.5), int(roof.sum())


@pytest.mark.parametrize(("tilt", "heading", "h_m"), [(25.0, 30.0, 20.0), (15.0, 250.0, 30.0)])
def test_box_building_appears_displaced_by_h_tan_tilt(
    tilt: float, heading: float, h_m: float, plain: UavSpec
) -> None:
    img, dsm, p = _box_scene(h_m)
    f = forward(heading)
    shift_px = h_m * math.tan(math.radians(tilt)) / GSD
    u, v = p + shift_px * f  # the optical axis passes through the roof centre
    cam = UavCamera(float(u), float(v), GSD, 256, heading, tilt, HEIGHT)
    uvp = render_view(img, dsm, cam, plain_view(tilt), plain)
    cx, cy, n = _roof_centroid(uvp)
    assert n > 500
    hit = cam.ground_hits(cx, cy)  # where a flat-ground reading puts the roof
    seen = np.array(cam.local_to_city(hit[0], hit[1]))
    displacement = seen - p
    assert np.linalg.norm(displacement - shift_px * f) <= 1.0  # +-1 px of h tan(tilt)
    assert displacement @ f > 0  # away from the camera
    # Without the DSM the roof texture stays where it lies on the map.
    flat = render_view(img, None, cam, plain_view(tilt), plain)
    fx, fy, _ = _roof_centroid(flat)
    hit = cam.ground_hits(fx, fy)
    assert np.linalg.norm(np.array(cam.local_to_city(hit[0], hit[1])) - p) <= 1.0


def test_building_occludes_the_ground_behind_it(plain: UavSpec) -> None:
    img, dsm, p = _box_scene(20.0, marker=True)
    tilt = 25.0
    u, v = p + 20.0 * math.tan(math.radians(tilt)) / GSD * forward(0.0)
    cam = UavCamera(float(u), float(v), GSD, 256, 0.0, tilt, HEIGHT)

    def cyan(x: NDArray[np.uint8]) -> int:
        b, g, r = (x[..., k].astype(int) for k in range(3))
        return int(((b > 200) & (g > 200) & (r < 80)).sum())

    assert cyan(render_view(img, None, cam, plain_view(tilt), plain)) > 50
    uvp = render_view(img, dsm, cam, plain_view(tilt), plain)
    assert cyan(uvp) == 0
    # The wall facing the camera shows, darker than the roof, below it in the image.
    cx, cy, _ = _roof_centroid(uvp)
    below = uvp[int(cy) + 30 : int(cy) + 34, int(cx) - 4 : int(cx) + 4].astype(int)
    assert (below[..., 0] > 120).all() and (below[..., 0] < 200).all()


def test_camera_projects_its_own_ground_hits_and_is_orthonormal() -> None:
    cam = UavCamera(300.0, 400.0, GSD, 256, 123.0, 27.0, HEIGHT, ground_m=12.5)
    assert np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(cam.R) == pytest.approx(1.0)
    px = np.array([0.0, 17.0, 128.0, 256.0])
    py = np.array([3.0, 256.0, 128.0, 99.0])
    hits = cam.ground_hits(px, py)
    assert np.allclose(hits[:, 2], 12.5)
    assert np.allclose(cam.project(hits), np.column_stack([px, py]), atol=1e-9)
    centre = cam.ground_hits(128.0, 128.0)  # the optical axis meets the pose centre
    assert np.allclose(centre[:2], 0.0, atol=1e-9)


def test_draws_are_independent_of_switches(plain: UavSpec) -> None:
    seq = uav_seed(42, "d1bc", 3, 4, 17)
    on = draw_view_params(np.random.default_rng(seq), UavSpec())
    off = draw_view_params(np.random.default_rng(uav_seed(42, "d1bc", 3, 4, 17)), plain)
    assert on.tilt_deg == off.tilt_deg and 0 <= on.tilt_deg <= 30
    assert (off.exposure, off.white_balance, off.gamma, off.haze_density_per_km) == (1, 0, 1, 0)
    assert 0.8 <= on.exposure <= 1.2 and 0.8 <= on.gamma <= 1.25
    other = draw_view_params(np.random.default_rng(uav_seed(42, "d1bc", 3, 4, 18)), UavSpec())
    assert other.tilt_deg != on.tilt_deg
