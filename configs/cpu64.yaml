# The paper's grid on this 2-core CPU: 64^3 fields, the paper's box low-pass |k_i| <= 8,
# kernel 5, z in U[-1, 1]^200; networks narrower than the paper's (LFG 128-64-32-16 instead of
# 512-256-128-64), same depth per octave. Widths timed with bench/train_step.py (issue 21:
# LFG step ~2.2x, HFG ~4.9x the 32^3 cpu profile's). Lengths, part floor,
# weight averaging, truncation and precision are chosen by equal-budget comparisons (docs/data.md,
# "Choosing the 64^3 profile"). Its nine models are shipped (checkpoints/cpu64/,
# checkpoints/train_all.sh cpu64 retrains them); not yet the default of the figures.
data:
  resolution: 64
  # >= 100 held-out test shapes per class (split 0.8 / 0.1 / 0.1).
  count: 1200
  # 4 voxels of 64^3 (the 32^3 cpu profile's physical truncation): ahead of 2 voxels in
  # equal-budget chair LFG runs (docs/data.md, "Choosing the 64^3 profile").
  truncation: 0.0625
  # exact within 8 voxels of 64^3, +-0.125 beyond (the scaled fields are the same for every
  # truncation <= the band): several times faster builds.
  sdf_band: 0.125
  # Thin parts of 4 voxels of 64^3 (the 32^3 data's physical thickness): ahead of 2 voxels at
  # every checkpoint of equal-budget chair LFG runs (docs/data.md, "Choosing the 64^3 profile").
  min_part_voxels: 4.0
spectral:
  cutoff: 8
lfg:
  channels: [128, 64, 32, 16]
voxel:
  channels: [128, 64, 32, 16]
hfg:
  base_channels: 16
  max_channels: 128
  depth: 4
  disc_channels: 16
  disc_layers: 3
  # The PatchGAN sees (low, 10 * high): the high part's spread is a tenth of the low part's.
  # At gain 1 (the paper's pair as it is) the HFG's power from |k| = 18 to 32 was a fifth to a
  # third of the data's; at 10, a half to two thirds (equal-budget chair HFGs, docs/evaluation.md).
  disc_high_gain: 10.0
voxel_train:
  # As the cpu profile (README "Where we differ"): D 1e-3, label smoothing, instance noise.
  lr_d: 1.0e-3
  label_smoothing: 0.1
  instance_noise: 0.1
train:
  batch_size: 16
  steps: 3000
  checkpoint_every: 200
  log_every: 10
  # Sample with a weight average of the generator; the raw one is measured beside it
  # (quality.csv and quality_ema.csv). Not in the paper (docs/differences.md).
  ema_decay: 0.999
  # bfloat16 mixed precision (autocast; weights, optimiser and losses float32): the same
  # quality as float32 in an equal-step chair LFG comparison at about half the step time
  # on this CPU (AVX512-BF16). Not in the paper (docs/differences.md).
  precision: bfloat16
render:
  # as the cpu profile: 512 px a shape.
  size: 512
