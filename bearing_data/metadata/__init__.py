"""Machine-readable metadata of a dataset: Croissant (``croissant``) and a STAC catalog
(``stac``), both built from what ``describe`` reads, with ``mlcroissant`` and ``pystac``
(the optional ``metadata`` extra, imported on use)."""

from __future__ import annotations

from bearing_data.metadata.croissant import CroissantReport, write_croissant
from bearing_data.metadata.describe import CITATION, EXTRA, check_license

__all__ = ["CITATION", "EXTRA", "CroissantReport", "check_license", "write_croissant"]
