# Bearing-UAV-90K: four 4096 x 4096 px cities at 0.25 m/px, 16 x 16 tiles of 256 px,
# 15 x 15 blocks per city, 100 poses per block = 90,000 samples (1,024 tiles, 900 blocks).
#
# By default every city is synthetic (deterministic, no downloads), centred where the paper's
# city is. With the real reference city images, swap any city for its file:
#   bearing-data build recipes/bearing-uav-90k.yaml --out bearing-uav-90k \
#     --city 34bc=/data/35.67091338738739_139.69289911300856_1791.95_1024_1024_4326_city.jpg \
#     --city 36bc=/data/<taipei>_4326_city.jpg --city 37bc=... --city 38bc=...
# (a JPEG with its sidecar JSON of the same stem, or with the reference file name, or a GeoTIFF).
name: bearing-uav-90k
description: Bearing-UAV-90K layout (paper Sec. 4.1) on four cities.
seed: 42
grid:
  tile_size: 256
  stride_tiles: 1
sampling:
  per_block: 100
  patch_size: 256
output:
  image_format: jpg
  jpeg_quality: 95
fit:
  fit: error
  shape: square
nodata:
  black_border: false   # true for JPEG cities with black map edges
  max_fraction: 0.0
cities:
  - id: 34bc
    name: Tokyo (synthetic stand-in)
    synthetic: {seed: 34, size: 4096, gsd: 0.25, center: [139.69289911300856, 35.67091338738739]}
  - id: 36bc
    name: Taipei (synthetic stand-in)
    synthetic: {seed: 36, size: 4096, gsd: 0.25, center: [121.5654, 25.0330]}
  - id: 37bc
    name: Singapore (synthetic stand-in)
    synthetic: {seed: 37, size: 4096, gsd: 0.25, center: [103.8198, 1.3521]}
  - id: 38bc
    name: San Francisco (synthetic stand-in)
    synthetic: {seed: 38, size: 4096, gsd: 0.25, center: [-122.4194, 37.7749]}
