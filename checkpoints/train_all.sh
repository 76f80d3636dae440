#!/usr/bin/env bash
# Retrain the shipped checkpoints from scratch: `make train` (PROFILE: the package's default).
#   checkpoints/train_all.sh [PROFILE]
# Full run folders (checkpoint.pt with optimizer and RNG states, log.csv, config.yaml) go to
# $PAPER_REPRO_RUNS (default build/runs/<profile>); every step resumes where it stopped
# (--resume when its run folder holds a checkpoint; a new run otherwise).
# What is shipped, per model, in checkpoints/<profile>/<class>/<kind>/: generator.pt
# (float16 inference weights + resolved profile + dataset manifest hash + git revision),
# config.yaml, log.csv and command.txt (the exact command that trained it).
set -euo pipefail
cd "$(dirname "$0")/.."
py=${PYTHON:-.venv/bin/python}
profile=${1:-$("$py" -c 'from paper_repro.config import DEFAULT_PROFILE; print(DEFAULT_PROFILE)')}
runs=${PAPER_REPRO_RUNS:-${PAPER_REPRO_BUILD:-build}/runs/$profile}
# DATASET_DIR pins an already built dataset folder (used as is, never rebuilt); by default
# each run builds or reuses the profile's procedural dataset (paper_repro.data.build).
dataset=()
[ -n "${DATASET_DIR:-}" ] && dataset=(--dataset-dir "$DATASET_DIR")
# Items are class:kind[:steps[:SETTINGS]]; steps overrides the profile's train.steps for that
# model, SETTINGS are comma-separated SECTION.KEY=VALUE given to it as --set (values without
# commas), e.g. table:lfg:1600:train.lr_g=2.5e-3,train.lr_d=1e-3.
# Order: what the figures need first (the LFG and HFG of the chair), then the rest. At the cpu
# profile the lengths are the shipped models' (each checkpoint's command.txt), chosen from the
# quality monitor's curves (docs/evaluation.md, "Status"): LFG 3000 (car 1500), chair HFG 2000 (the profile's
# train.steps), other HFGs 1500, voxel baselines 1000.
default_order="chair:lfg chair:hfg table:lfg car:lfg chair:voxel table:hfg car:hfg table:voxel car:voxel"
[ "$profile" = cpu ] && default_order="chair:lfg:3000 chair:hfg table:lfg:3000 car:lfg:1500 chair:voxel:1000 \
table:hfg:1500 car:hfg:1500 table:voxel:1000 car:voxel:1000"
# cpu64 (docs/data.md, "Choosing the 64^3 profile"): the table LFG with the voxel baseline's
# optimiser settings (with the paper's rates it collapsed), lengths from the monitor.
[ "$profile" = cpu64 ] && default_order="chair:lfg:2000 chair:hfg:1000 \
table:lfg:1600:train.lr_g=2.5e-3,train.lr_d=1e-3,train.label_smoothing=0.1,train.instance_noise=0.1 \
car:lfg:1200 chair:voxel:1000 table:hfg:1000 car:hfg:1000 table:voxel:800 car:voxel:800"
order=${TRAIN_ORDER:-$default_order}
# TRAIN_ARGS: more arguments for every run, recorded in command.txt, e.g. "--set
# train.num_threads=1" for two chains side by side on a 2-core machine (a speed setting: it
# does not change what is computed) or "--set train.seed=1".
read -r -a extra_args <<< "${TRAIN_ARGS:-}"
for item in $order; do
  IFS=: read -r category kind steps sets <<< "$item"
  steps_arg=()
  [ -n "$steps" ] && steps_arg=(--steps "$steps")
  set_args=()
  IFS=, read -r -a set_items <<< "${sets:-}"
  for kv in "${set_items[@]}"; do set_args+=(--set "$kv"); done
  run="$runs/$category/$kind"
  resume=()
  [ -f "$run/checkpoint.pt" ] && resume=(--resume)
  cmd=("$py" -m paper_repro train "$kind" --profile "$profile" --class "$category" --out "$run" "${resume[@]}" --no-progress "${steps_arg[@]}" "${set_args[@]}" "${dataset[@]}" "${extra_args[@]}")
  echo "== $(date +%T) ${cmd[*]}"
  "${cmd[@]}"
  ship="checkpoints/$profile/$category/$kind"
  mkdir -p "$ship"
  cp "$run/generator.pt" "$run/config.yaml" "$run/log.csv" "$ship/"
  for f in quality.csv quality_ema.csv; do [ -f "$run/$f" ] && cp "$run/$f" "$ship/"; done
  echo "python -m paper_repro train $kind --profile $profile --class $category --out RUN_DIR${steps:+ --steps $steps}${set_args[*]:+ ${set_args[*]}}${TRAIN_ARGS:+ $TRAIN_ARGS}" > "$ship/command.txt"
done
