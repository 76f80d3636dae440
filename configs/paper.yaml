# The paper's setting (Jiang & Marcus, Sec. 4): 64^3 SDF, z in R^200, LFG widths
# 512-256-128-64 with 5^3 up-convolutions, low-pass keeping modes |k_i| <= 8.
# Every value not named here is the dataclass default in paper_repro/config.py,
# which already is the paper's. Meant for a GPU.
data:
  resolution: 64
  count: 2048
  # The paper does not state its SDF scaling. 2 voxels of the grid, as chosen by measurement
  # at the cpu profile (docs/data.md, "Scaling for tanh"); not measured at 64^3.
  truncation: 0.03125
  # The builder stores the SDF exact within 8 voxels of 64^3 (4x the truncation, so the
  # scaling comparison's 2-8 voxels all see exact fields) and +-0.125 beyond: faster builds
  # (docs/benchmarks.md). Datasets go to data/<source>/r64-band0.125.
  sdf_band: 0.125
# The voxel baseline as Wu et al. trained it: their rates (the defaults) and batch 100.
voxel_train:
  batch_size: 100
train:
  batch_size: 32
  steps: 20000
