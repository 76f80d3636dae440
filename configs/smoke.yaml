# Tiny: seconds on a CPU, for tests and CI. Not meant to learn anything.
data:
  resolution: 16
  count: 12
spectral:
  cutoff: 2
lfg:
  z_dim: 16
  channels: [16, 8]
voxel:
  z_dim: 16
  channels: [16, 8]
hfg:
  base_channels: 4
  max_channels: 16
  depth: 2
  disc_channels: 4
  disc_layers: 2
train:
  batch_size: 4
  steps: 4
  checkpoint_every: 2
  log_every: 1
render:
  size: 96
