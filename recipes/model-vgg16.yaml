# Bearing-UAV, the paper's setting (Sec. 4.2, CONVENTIONS section 9): VGG-16 truncated at
# features[:23] (ImageNet weights, frozen), GLUF with K=4 centres of D=256, RCE [2, 64, 256, KD],
# PSG, cross-attention, heads [2KD+2 = 2050, 1024, 256, 64, 2]; Smooth-L1 0.8 / 0.2, Adam 5e-5,
# batch 16, 100 epochs, ReduceLROnPlateau (x0.5), best checkpoint by validation loss.
#   bearing-data train DATASET --config recipes/model-vgg16.yaml --out run-vgg16 \
#     --backbone-weights vgg16-397923af.pth      # torchvision's ImageNet state dict, on disk
# Meant for a GPU (--device cuda); nothing is downloaded.
model:
  backbone: vgg16
  backbone_weights: null
  freeze_backbone: true
  image_size: 256
  clusters: 4
  dim: 256
  nonlocal_block: true
  pooling: gluf
  rce: true
  rce_hidden: [64, 256]
  psg: true
  psg_source: embedded
  cross_attention: true
  attention_reduction: 1
  head_hidden: [1024, 256, 64]
  heading_uses_psg: true
data:
  view: target
  weather: false
  train_split: train
  val_split: val
  preload: false
  samples_per_block: 1
  augment: none
  rotate90: false
train:
  epochs: 100
  batch_size: 16
  lr: 5.0e-5
  weight_decay: 0.0
  loss_weights: [0.8, 0.2]
  smooth_l1_beta: 1.0
  plateau_factor: 0.5
  plateau_patience: 3
  val_every: 0
  seed: 0
  threads: 2
  device: cpu
