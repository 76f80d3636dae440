# kind: lfg
# category: chair
# manifest_hash: 8389904940f3a85198e3bcf8f5bc43a16d502a1dc03f3ae9d122eb62c0319271
# git_rev: 01670c64fd49e0d05b3f228b8cd3aa0f32e6c016+dirty
# seed: 0
name: cpu
data:
  source: procedural
  resolution: 32
  count: 512
  padding: 0.05
  truncation: 0.25
  split:
  - 0.8
  - 0.1
  - 0.1
  seed: 0
spectral:
  cutoff: 4
  mask: box
lfg:
  z_dim: 200
  channels:
  - 128
  - 64
  - 32
  kernel_size: 5
hfg:
  base_channels: 16
  max_channels: 64
  depth: 3
  kernel_size: 4
  dropout: 0.0
  disc_channels: 16
  disc_layers: 2
voxel:
  z_dim: 200
  channels:
  - 128
  - 64
  - 32
  kernel_size: 4
train:
  batch_size: 16
  steps: 3000
  lr_g: 0.0005
  lr_d: 0.0002
  beta1: 0.5
  beta2: 0.999
  d_skip_accuracy: 0.8
  l1_lambda: 100.0
  checkpoint_every: 200
  log_every: 10
  seed: 0
  num_threads: 0
