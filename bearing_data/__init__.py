"""bearing-data: build, curate, validate and publish UAV-to-satellite cross-view datasets.

The core builder (geometry, georeference, tiling, sampling, rendering) needs only numpy,
OpenCV, rasterio and pyproj; the reference model lives behind the optional ``[model]`` extra.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
