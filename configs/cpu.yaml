# What a 2-core CPU trains in about an hour per model: 32^3 grids, cutoff scaled with
# resolution (4 at 32^3 keeps the same fraction of the spectrum as 8 at 64^3), narrower nets.
data:
  resolution: 32
  count: 512
spectral:
  cutoff: 4
lfg:
  channels: [256, 128, 64]
voxel:
  channels: [256, 128, 64]
hfg:
  base_channels: 16
  max_channels: 128
  depth: 3
  disc_channels: 16
  disc_layers: 2
train:
  batch_size: 32
  steps: 3000
  checkpoint_every: 250
  log_every: 10
