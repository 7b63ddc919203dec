"""Where city images come from: ``georef`` (pixel <-> CRS <-> WGS84), ``city`` (ingesting a
GeoTIFF or reference-layout JPEG), ``reference`` (the reference layout's names and sidecars) and
``synth`` (synthetic cities)."""
