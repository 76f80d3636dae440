# kind: hfg
# category: chair
# manifest_hash: 399904628149899164b4e36f71da76cf492ad64e183552980b05003ef8b12c68
# git_rev: 01910fd14e23213dfbe95d058558dc7c23e989c2+dirty
# seed: 0
name: cpu64
data:
  source: procedural
  resolution: 64
  count: 1200
  padding: 0.05
  truncation: 0.0625
  sdf_band: 0.125
  split:
  - 0.8
  - 0.1
  - 0.1
  seed: 0
  min_part_voxels: 4.0
  sdf_mode: boundary
spectral:
  cutoff: 8
  mask: box
lfg:
  z_dim: 200
  channels:
  - 128
  - 64
  - 32
  - 16
  kernel_size: 5
hfg:
  base_channels: 16
  max_channels: 128
  depth: 4
  kernel_size: 4
  dropout: 0.0
  disc_channels: 16
  disc_layers: 3
  disc_high_gain: 10.0
voxel:
  z_dim: 200
  channels:
  - 128
  - 64
  - 32
  - 16
  kernel_size: 4
train:
  batch_size: 16
  steps: 1000
  lr_g: 0.0005
  lr_d: 0.0002
  beta1: 0.5
  beta2: 0.999
  d_skip_accuracy: 0.8
  l1_lambda: 100.0
  instance_noise: 0.0
  label_smoothing: 0.0
  ema_decay: 0.999
  precision: bfloat16
  checkpoint_every: 200
  log_every: 10
  seed: 0
  num_threads: 1
voxel_train:
  batch_size: null
  lr_g: 0.0025
  lr_d: 0.001
  beta1: 0.5
  d_skip_accuracy: null
  instance_noise: 0.1
  label_smoothing: 0.1
render:
  size: 512
  scene_scale: 4
