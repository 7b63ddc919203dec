# Bearing-UAV on a CPU: the paper's architecture (GLUF, RCE, PSG, cross-attention, dual heads)
# and loss on a small CNN backbone trained from scratch, at 64 px inputs (a 256 px patch at
# 0.25 m/px becomes 1 m/px). Sized for a 2-core CPU: one step of 32 samples takes well under
# a second. The paper's loss (Smooth-L1, 0.8 / 0.2) is the default here too; the options are
# switches (README "Reference model" says which split each figure was measured on; choose
# between them on val with benchmarks/model_honest.py): a heading-only warm-up, equal loss
# weights and a final cosine anneal:
#   bearing-data train DATASET --config recipes/model-tiny.yaml --out run-tiny \
#     --set train.warmup_steps=1000 --set 'train.loss_weights=[0.5,0.5]' \
#     --set train.anneal_fraction=0.3
model:
  backbone: tiny
  freeze_backbone: false
  tiny_channels: [32, 64, 96, 128]
  tiny_strides: [2, 2, 2, 1]
  image_size: 64
  clusters: 4
  dim: 64
  nonlocal_block: true
  pooling: gluf
  rce: true
  rce_hidden: [32, 128]
  psg: true
  psg_source: embedded
  cross_attention: true
  attention_reduction: 1
  head_hidden: [256, 64]
  heading_uses_psg: true
data:
  view: target
  weather: false
  train_split: train
  val_split: val
  preload: true
  samples_per_block: 4
  augment: none
  rotate90: false
train:
  epochs: 100
  batch_size: 32
  lr: 1.0e-3
  weight_decay: 0.0
  loss_weights: [0.8, 0.2]
  smooth_l1_beta: 1.0
  plateau_factor: 0.5
  plateau_patience: 3
  val_every: 500
  val_limit: 2000
  max_minutes: 30
  log_every: 50
  seed: 0
  threads: 2
  device: cpu
