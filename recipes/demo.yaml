# Demo build: one synthetic 2048 x 2048 px city at 0.25 m/px (512 m square), 8 x 8 tiles,
# 7 x 7 blocks, 100 poses per block = 4,900 satellite-view samples, 980 of them with a UAV
# view. No downloads.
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
# UAV views (UVPs): a pinhole camera 204.5 m above ground (0.25 m/px: a 64 m nadir footprint),
# tilted 0-30 deg forward along the heading and ray-cast into the city's DSM, with a photometric
# gap. Rendered for the first 20 samples of every block (980 views; per_block: null = all).
uav:
  tilt_deg: [0, 30]
  per_block: 20
  photometric: {exposure: [0.8, 1.2], white_balance: [-0.08, 0.08], gamma: [0.8, 1.25]}
  haze: {density_per_km: [0.0, 1.2]}
  shadow: {probability: 0.5, strength: [0.25, 0.5], sun_elevation_deg: [35, 65]}
