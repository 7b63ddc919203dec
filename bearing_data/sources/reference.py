"""The reference layout's naming and sidecar JSON (CONVENTIONS sections 1, 5 and 10).

City images are named ``{lat}_{lng}_{alt}_{height_m}_{width_m}_4326_city.jpg`` with a sidecar
JSON of the same stem; exported folders carry a resolution tag and the city id, e.g.
``sat_254k_37bc_b15_s100``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bearing_data.errors import GeoreferenceError
from bearing_data.sources.georef import Georeference

__all__ = [
    "SIDECAR_FIELDS",
    "ReferenceName",
    "georeference_from_name",
    "georeference_from_sidecar",
    "parse_reference_name",
    "pyramid_columns",
    "reference_name",
    "resolution_tag",
    "sidecar_from_georeference",
]

SIDECAR_FIELDS: tuple[str, ...] = (
    "image", "lat", "lng", "height_meter", "width_meter", "height_pixel", "width_pixel",
    "coorsys", "lat_per_pixel", "lng_per_pixel", "latm_per_pixel", "lngm_per_pixel",
    "left_mid", "right_mid", "top_mid", "bottom_mid", "alt", "roll", "pitch", "yaw", "time",
)  # fmt: skip
_NUMERIC_REQUIRED = ("lat", "lng", "height_pixel", "width_pixel", "lat_per_pixel", "lng_per_pixel")

_NUM = r"-?\d+(?:\.\d+)?"
_NAME_RE = re.compile(
    rf"^(?P<lat>{_NUM})_(?P<lng>{_NUM})_(?P<alt>{_NUM})_(?P<h>{_NUM})_(?P<w>{_NUM})_4326_city$"
)

#: Metres per degree of the reference's lon/lat grid (of latitude; of longitude times cos lat).
REFERENCE_M_PER_DEGREE = 111_000.0

#: The reference's pyramid levels of one city (CONVENTIONS section 1, reference config): ground
#: resolution in m/px -> (resolution tag, ``pyr``). Level ``pyr`` flies at ``pyr`` times
#: :data:`REFERENCE_ALT_UNIT` and its 256 px patch covers ``32 * pyr`` m.
REFERENCE_LEVELS: dict[float, tuple[str, int]] = {
    0.125: ("124k", 1),
    0.25: ("254k", 2),
    0.5: ("504k", 4),
    1.0: ("1m4k", 8),
}
#: Camera altitude (m) of pyramid level 1 (0.125 m/px) in the reference config.
REFERENCE_ALT_UNIT = 102.2628
#: Relative difference from a reference resolution still counted as that level.
_LEVEL_TOLERANCE = 0.02
#: Image sizes (px) that carry a reference tag: the reference's 4096 px cities and the
#: pyramid levels of one 1024 m city (8192 / 4096 / 2048 / 1024 px).
_TAGGED_SIZES = {0.125: (4096, 8192), 0.25: (4096,), 0.5: (4096, 2048), 1.0: (4096, 1024)}


@dataclass(frozen=True)
class ReferenceName:
    """Fields encoded in a reference-layout city file name."""

    lat: float
    lng: float
    alt: float
    height_m: float
    width_m: float


def parse_reference_name(path: Path) -> ReferenceName | None:
    """Parse ``{lat}_{lng}_{alt}_{h}_{w}_4326_city.*``; None when the name does not follow it."""
    m = _NAME_RE.match(path.stem)
    if not m:
        return None
    return ReferenceName(
        float(m["lat"]), float(m["lng"]), float(m["alt"]), float(m["h"]), float(m["w"])
    )


def reference_name(lat: float, lng: float, alt: float, height_m: float, width_m: float) -> str:
    """File stem in the reference pattern (metres written without a trailing ``.0``)."""

    def fmt(v: float) -> str:
        return str(int(v)) if float(v).is_integer() else repr(float(v))

    return f"{lat!r}_{lng!r}_{alt:.2f}_{fmt(height_m)}_{fmt(width_m)}_4326_city"


def _reference_gsd(gsd: float) -> float | None:
    """The reference resolution ``gsd`` is (within 2 %), else None."""
    return next((g for g in REFERENCE_LEVELS if math.isclose(gsd, g, rel_tol=_LEVEL_TOLERANCE)),
                None)  # fmt: skip


def resolution_tag(gsd: float, size: int) -> str:
    """Tag such as ``254k`` (0.25 m/px, 4096 px): ground resolution digits plus size in k.

    The reference's own tags (``124k``, ``254k``, ``504k``, ``1m4k``) for its 4096 px cities and
    for the pyramid levels of one 1024 m city (0.125 m at 8192 px ... 1 m at 1024 px).
    """
    ref = _reference_gsd(gsd)
    if ref is not None and size in _TAGGED_SIZES[ref]:
        return REFERENCE_LEVELS[ref][0]
    size_k = f"{round(size / 1024)}k" if size >= 1024 else f"{size}p"
    res = f"{round(gsd)}m" if gsd >= 1 else f"{int(gsd * 100):02d}"
    return f"{res}{size_k}"


def pyramid_columns(gsd: float, patch_size: int, camera_height_m: float) -> dict[str, float]:
    """The reference loader's optional columns for a sample (CONVENTIONS section 1).

    ``pyr``: the pyramid level, 1 / 2 / 4 / 8 at 0.125 / 0.25 / 0.5 / 1 m/px (within 2 %), else
    ``gsd / 0.125``; ``alt``: the level's camera altitude, ``102.2628 m * pyr``; ``fov``: the
    patch's ground width at the level's resolution, ``patch_size * 0.125 m * pyr`` (64 m for a
    256 px patch at 0.25 m); ``alt_norm``: the sample's camera height over ``alt`` (1.0 when the
    camera flies at the level's altitude, the reference loader's default).
    """
    ref = _reference_gsd(gsd)
    pyr = float(REFERENCE_LEVELS[ref][1]) if ref is not None else gsd / 0.125
    alt = REFERENCE_ALT_UNIT * pyr
    return {"pyr": pyr, "alt": alt, "alt_norm": camera_height_m / alt,
            "fov": patch_size * 0.125 * pyr}  # fmt: skip


def _number(sidecar: dict[str, Any], key: str, source: Path) -> float:
    if key not in sidecar:
        raise GeoreferenceError(
            f"sidecar '{source}' has no field '{key}'",
            f"add '{key}' (fields: {', '.join(_NUMERIC_REQUIRED)})",
        )
    value = sidecar[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GeoreferenceError(
            f"sidecar '{source}' field '{key}' is {value!r}, not a finite number",
            f"write '{key}' as a JSON number",
        )
    return float(value)


def georeference_from_sidecar(
    sidecar: dict[str, Any], source: Path, width: int, height: int
) -> Georeference:
    """Georeference of an image from its reference sidecar, checked against the pixel size."""
    vals = {k: _number(sidecar, k, source) for k in _NUMERIC_REQUIRED}
    if not -90.0 <= vals["lat"] <= 90.0:
        raise GeoreferenceError(
            f"sidecar '{source}' lat {vals['lat']} is outside [-90, 90]",
            "lat must be the image centre's latitude in degrees",
        )
    if not -180.0 <= vals["lng"] <= 180.0:
        raise GeoreferenceError(
            f"sidecar '{source}' lng {vals['lng']} is outside [-180, 180]",
            "lng must be the image centre's longitude in degrees",
        )
    if vals["lat_per_pixel"] <= 0 or vals["lng_per_pixel"] <= 0:
        raise GeoreferenceError(
            f"sidecar '{source}' has non-positive lat_per_pixel/lng_per_pixel",
            "both are degrees per pixel and must be > 0",
        )
    if (int(vals["width_pixel"]), int(vals["height_pixel"])) != (width, height):
        raise GeoreferenceError(
            f"sidecar '{source}' says {int(vals['width_pixel'])}x{int(vals['height_pixel'])} px "
            f"but the image is {width}x{height} px",
            "use the sidecar written for this image",
        )
    return Georeference.from_reference_grid(
        vals["lat"], vals["lng"], vals["lat_per_pixel"], vals["lng_per_pixel"], width, height
    )


def georeference_from_name(name: ReferenceName, width: int, height: int) -> Georeference:
    """Georeference from a reference file name alone: the reference's own grid (CONVENTIONS
    section 1), ``lat_per_pixel = height_m / H / 111000`` and ``lng_per_pixel = width_m / W /
    (111000 cos lat0)``, so the reference labels (route files' ``xy``/``lnglat``) land where the
    reference code puts them. True metres still come from the geodesic on this grid."""
    if not -90.0 < name.lat < 90.0 or not -180.0 <= name.lng <= 180.0:
        raise GeoreferenceError(
            f"file name gives lat {name.lat}, lng {name.lng}, outside the valid range",
            "rename the file with the centre's real latitude and longitude",
        )
    lat_pp = name.height_m / height / REFERENCE_M_PER_DEGREE
    lng_pp = name.width_m / width / (REFERENCE_M_PER_DEGREE * math.cos(math.radians(name.lat)))
    return Georeference.from_reference_grid(name.lat, name.lng, lat_pp, lng_pp, width, height)


def _lon_span(west: float, east: float) -> float:
    """Degrees of longitude from ``west`` to ``east``, across the antimeridian when needed."""
    span = east - west
    return span + 360.0 if span < -180.0 else span


def sidecar_from_georeference(
    georef: Georeference,
    image_name: str,
    *,
    alt: float = 0.0,
    time: str = "",
) -> dict[str, Any]:
    """The reference sidecar of an image, its lon/lat grid linearised at the centre.

    For a projected image the reference's linear lon/lat grid is an approximation (error well
    under a pixel over a 1 km city); the exact georeference stays in the dataset's own records.
    """
    w, h = georef.width, georef.height
    lon0, lat0 = georef.center_lonlat
    lon_l, lat_l = georef.pixel_to_lonlat(0.0, h / 2)
    lon_r, lat_r = georef.pixel_to_lonlat(float(w), h / 2)
    lon_t, lat_t = georef.pixel_to_lonlat(w / 2, 0.0)
    lon_b, lat_b = georef.pixel_to_lonlat(w / 2, float(h))
    width_m = georef.distance((0.0, h / 2), (float(w), h / 2))
    height_m = georef.distance((w / 2, 0.0), (w / 2, float(h)))
    return {
        "image": image_name,
        "lat": lat0,
        "lng": lon0,
        "height_meter": height_m,
        "width_meter": width_m,
        "height_pixel": h,
        "width_pixel": w,
        "coorsys": 4326,
        "lat_per_pixel": float(lat_t - lat_b) / h,
        "lng_per_pixel": _lon_span(float(lon_l), float(lon_r)) / w,
        "latm_per_pixel": height_m / h,
        "lngm_per_pixel": width_m / w,
        "left_mid": [float(lat_l), float(lon_l)],
        "right_mid": [float(lat_r), float(lon_r)],
        "top_mid": [float(lat_t), float(lon_t)],
        "bottom_mid": [float(lat_b), float(lon_b)],
        "alt": alt,
        "roll": 0.0,
        "pitch": -90.0,
        "yaw": 0.0,
        "time": time,
    }
