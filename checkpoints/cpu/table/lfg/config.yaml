# kind: lfg
# category: table
# manifest_hash: 1885ae31bf7c5b0ec27a45b1e3bd2589b5eb8497079adb5a1cb4ff1a3415d9f1
# git_rev: a02b03b388e3f987e87827fbf9a35c67552353d3
# seed: 0
name: cpu
data:
  source: procedural
  resolution: 32
  count: 512
  padding: 0.05
  truncation: 0.0625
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
  instance_noise: 0.0
  label_smoothing: 0.0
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
