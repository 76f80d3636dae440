# What a 2-core CPU trains in under an hour per model (measured with
# bench/train_step.py: 1.2 to 2.9 s per LFG step at batch 16 on 2 cores, by load); the nine
# shipped models (3 classes x LFG, HFG, voxel) take about four hours of such a machine.
# 32^3 grids; the cutoff scales with resolution (4 at 32^3 keeps the same fraction of the
# spectrum as the paper's 8 at 64^3); widths a quarter of the paper's, same depth per octave.
data:
  resolution: 32
  count: 512
  # 2 voxels of 32^3: thin parts keep inside values near -1 instead of ~0.06 of the range.
  # Chosen by equal-budget chair LFG runs of 2, 4 and 8 voxels (docs/data.md, "Scaling for tanh").
  truncation: 0.0625
spectral:
  cutoff: 4
lfg:
  channels: [128, 64, 32]
voxel:
  channels: [128, 64, 32]
hfg:
  base_channels: 16
  max_channels: 64
  depth: 3
  disc_channels: 16
  disc_layers: 2
voxel_train:
  # Wu et al.'s G rate 2.5e-3 and beta1 0.5 (the TrainOverrides defaults). Their D rate 1e-5
  # left D unable to tell real from generated at this budget (COV-CD 0.017 at step 200, the
  # docs/differences.md): D 1e-3, one-sided label smoothing and instance noise instead.
  lr_d: 1.0e-3
  label_smoothing: 0.1
  instance_noise: 0.1
train:
  batch_size: 16
  # The shipped models' own lengths (LFG 3000, car LFG 1500, chair HFG 2000, other HFGs
  # 1500, voxel 1000) are in checkpoints/train_all.sh and each command.txt; notebooks run
  # with train=True use this value for every model.
  steps: 2000
  checkpoint_every: 200
  log_every: 10
render:
  # 512 px a shape (Fig. 4: 2048 px, atlases of 512 texels per unit): sharp enough on a CPU.
  size: 512
