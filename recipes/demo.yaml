# Demo build: one synthetic 2048 x 2048 px city at 0.25 m/px (512 m square), 8 x 8 tiles,
# 7 x 7 blocks, 100 poses per block = 4,900 satellite-view samples. No downloads.
#   bearing-data build recipes/demo.yaml --out demo-dataset
name: bearing-demo
description: One synthetic city, reference settings (256 px tiles, 2x2 blocks, 100 poses per block).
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
cities:
  - id: d1bc
    name: Demo City (synthetic)
    synthetic:
      seed: 1
      size: 2048
      gsd: 0.25
      center: [139.6929, 35.6709]
