#!/usr/bin/env bash
# The cpu64 profile's equal-budget comparisons (issue 21, docs/data.md "Choosing the 64^3
# profile"): chair LFG runs that differ in one setting each, the same steps, seed and data
# size, every run keeping its weight average (train.ema_decay) beside the raw generator, so
# one run also compares averaged with raw sampling. Resumable: a run whose folder holds a
# checkpoint continues.
# The runs build and read their 480-chair data under their own data root, so they never touch
# the 1200-shape dataset the shipped models train on.
#   checkpoints/compare64.sh NAME [STEPS]
#   NAME: p2t2 | p4t2 | p4t4 | p4t2bf | p4t4bf | p4t2bfb32 | p4t4bfb32
set -euo pipefail
cd "$(dirname "$0")/.."
name=$1
steps=${2:-1000}
py=${PYTHON:-.venv/bin/python}
runs=${PAPER_REPRO_RUNS:-build/runs}/cpu64-compare
# 480 chairs (384 train, the rest val/test): the same data size in every run.
common=(--profile cpu64 --class chair --no-progress --set train.num_threads=1 --set data.count=480
        --data-root "$runs/data" --set train.precision=float32 --set data.truncation=0.03125)
t4=(--set data.truncation=0.0625)                                # 4-voxel truncation
bf=(--set train.precision=bfloat16)                              # bfloat16 mixed precision
case $name in
  p2t2) extra=(--set data.min_part_voxels=2) ;;                  # 2-voxel parts, 2-voxel truncation
  p4t2) extra=() ;;                                              # 4-voxel parts (the profile's)
  p4t4) extra=("${t4[@]}") ;;
  p4t2bf) extra=("${bf[@]}") ;;
  p4t4bf) extra=("${t4[@]}" "${bf[@]}") ;;
  p4t2bfb32) extra=("${bf[@]}" --set train.batch_size=32); steps=$((steps / 2)) ;;  # batch 32, same samples seen
  p4t4bfb32) extra=("${t4[@]}" "${bf[@]}" --set train.batch_size=32); steps=$((steps / 2)) ;;  # the profile's, batch 32
  *) echo "unknown comparison $name" >&2; exit 2 ;;
esac
out="$runs/$name"
resume=()
[ -f "$out/checkpoint.pt" ] && resume=(--resume)
exec "$py" -m paper_repro train lfg "${common[@]}" "${extra[@]}" --out "$out" --steps "$steps" "${resume[@]}"
