"""Synthetic cities as files: a UTM GeoTIFF, a DSM GeoTIFF and the reference sidecar JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TypedDict, Unpack

from bearing_data.errors import OutputPathError, ParameterError
from bearing_data.io.codecs import write_atomic
from bearing_data.sources.city import CityImage, write_geotiff
from bearing_data.sources.georef import Georeference
from bearing_data.sources.reference import sidecar_from_georeference
from bearing_data.sources.synth.city import generate_city

__all__ = ["CityOptions", "synthetic_city", "write_synthetic_city"]


class CityOptions(TypedDict, total=False):
    """The keyword options of :func:`synthetic_city` that a written city takes too (the
    defaults are that function's)."""

    seed: int
    size: int
    gsd: float
    center: tuple[float, float]


def synthetic_city(
    city_id: str,
    *,
    seed: int = 0,
    size: int = 4096,
    gsd: float = 0.25,
    center: tuple[float, float] = (139.6929, 35.6709),
    height: int | None = None,
) -> CityImage:
    """Generate a synthetic city in memory, georeferenced in the UTM zone of ``center``."""
    if size < 32 or (height is not None and height < 32):
        raise ParameterError(f"synthetic city size {size} is too small", "use --size 512 or more")
    if seed < 0:
        raise ParameterError(f"seed {seed} is negative", "give a seed of 0 or more")
    if not gsd > 0:
        raise ParameterError(f"gsd {gsd} must be positive", "give metres per pixel, e.g. 0.25")
    city = generate_city(size, gsd, seed, height=height)
    h, w = city.rgb.shape[:2]
    georef = Georeference.north_up_utm(w, h, gsd, center)
    return CityImage(
        city_id=city_id,
        rgb=city.rgb,
        georef=georef,
        valid=None,
        source=Path(f"synthetic:seed={seed}"),
        dsm=city.dsm,
    )


def write_synthetic_city(out: Path, **options: Unpack[CityOptions]) -> tuple[Path, Path, Path]:
    """Write ``OUT.tif`` (RGB), ``OUT.dsm.tif`` (heights, metres) and ``OUT.json`` (sidecar) of
    the city :func:`synthetic_city` makes with ``options``."""
    if out.suffix.lower() not in (".tif", ".tiff"):
        raise ParameterError(f"'{out}' does not end in .tif", "name the output like city.tif")
    if out.exists() and out.is_dir():
        raise ParameterError(f"'{out}' is a folder", "give a file path such as city.tif")
    city = synthetic_city("syn", **options)
    dsm_path = out.with_name(f"{out.stem}.dsm.tif")
    sidecar_path = out.with_suffix(".json")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(
            f"cannot write to folder '{out.parent}' ({exc.strerror or exc})",
            "choose a folder you can write to",
        ) from exc
    written: list[Path] = []
    try:
        write_geotiff(out, city.rgb, city.georef)
        written.append(out)
        if city.dsm is not None:
            write_geotiff(dsm_path, city.dsm, city.georef)
            written.append(dsm_path)
        sidecar = sidecar_from_georeference(city.georef, out.name)
        # json, not output.json_bytes: orjson writes small floats as 2.2e-6, not 2.2e-06.
        write_atomic(sidecar_path, (json.dumps(sidecar, indent=2) + "\n").encode())
    except BaseException:
        for p in written:
            p.unlink(missing_ok=True)
        raise
    return out, dsm_path, sidecar_path
