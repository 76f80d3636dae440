# The paper's setting (Jiang & Marcus, Sec. 4): 64^3 SDF, z in R^200, LFG widths
# 512-256-128-64 with 5^3 up-convolutions, low-pass keeping modes |k_i| <= 8.
# Every value not named here is the dataclass default in paper_repro/config.py,
# which already is the paper's. Meant for a GPU.
data:
  resolution: 64
  count: 2048
train:
  batch_size: 32
  steps: 20000
