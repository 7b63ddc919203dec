"""``synth``: write a synthetic city (GeoTIFF + DSM + sidecar) to use like a real one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bearing_data.cli._common import console

__all__ = ["synth_cmd"]


def synth_cmd(
    out: Annotated[Path, typer.Argument(help="Output GeoTIFF path, e.g. city.tif.")],
    seed: Annotated[int, typer.Option(help="Seed: the same seed gives the same city.")] = 0,
    size: Annotated[int, typer.Option(help="Width and height in pixels.")] = 4096,
    gsd: Annotated[float, typer.Option(help="Ground sampling distance, metres per pixel.")] = 0.25,
    lon: Annotated[float, typer.Option(help="Longitude of the image centre.")] = 139.6929,
    lat: Annotated[float, typer.Option(help="Latitude of the image centre.")] = 35.6709,
) -> None:
    """Generate a deterministic synthetic city: roads, buildings with shadows, trees, water.

    Writes OUT (RGB GeoTIFF in the UTM zone of the centre), OUT.dsm.tif (heights in metres)
    and OUT.json (the reference-layout sidecar).
    """
    import time

    from bearing_data.sources.synth.io import write_synthetic_city

    t0 = time.perf_counter()
    paths = write_synthetic_city(out, seed=seed, size=size, gsd=gsd, center=(lon, lat))
    console.print(f"wrote {', '.join(str(p) for p in paths)} in {time.perf_counter() - t0:.1f} s")
