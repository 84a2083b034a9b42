#!/usr/bin/env bash
# SKIL-H on pick_mouse (and grasp_cup_handle with TASK=grasp_cup_handle): one dataset of 10
# robot demonstrations followed by 20 human videos, ground-truth trajectory labels, then
# SKIL-H with 20 and 0 human videos and SKIL on the same 10 demonstrations, each evaluated once
# on each of the 10 unseen instances (150-tick episodes).
# Usage: docs/results/skil_h.sh [OUT_DIR]   (about 1 h 45 min on 2 cores; SKIL=path to use
# another binary, TRACKER=lucas-kanade for the real tracker's labels)
set -euo pipefail
task=${TASK:-pick_mouse}
out=${1:-/tmp/skil-h}/$task
skil=${SKIL:-target/release/skil}
tracker=${TRACKER:-ground-truth}
# Both arms and SKIL train at the learning rate that fits pick_mouse's demonstrations
# (docs/results/learning_quality.md: 1e-4 over 3000 steps underfits), each module 3000 steps.
lr=(--set policy.train.lr=1e-3)
if [ ! -f "$out/tracks/$tracker.safetensors" ]; then
  "$skil" collect "tasks/real/$task.toml" --episodes 10 --out "$out" --overwrite
  "$skil" collect "tasks/real/$task.toml" --embodiment human --episodes 20 --seed 1000 \
    --append --out "$out"
  "$skil" reference "tasks/real/$task.toml" --dataset "$out"
  "$skil" track "tasks/real/$task.toml" --dataset "$out" --tracker "$tracker"
fi
for h in 20 10 0; do
  set_h=(--set "policy.train.human_demos=$h" "${lr[@]}")
  run="$out/skil_h_${tracker}_${h}h"
  "$skil" train "tasks/skil_h/$task.toml" --dataset "$out" --out "$run" --tracker "$tracker" \
    --max-steps 3000 --overwrite "${set_h[@]}"
  "$skil" eval "tasks/skil_h/$task.toml" --checkpoint "$run/best.safetensors" --split test \
    --episodes 10 --episodes-per-instance 1 --max-steps 150 --out "$run/eval_test" --overwrite \
    "${set_h[@]}"
done
"$skil" train "tasks/real/$task.toml" --dataset "$out" --out "$out/skil_10r" --demos 10 \
  --max-steps 3000 --overwrite "${lr[@]}"
"$skil" eval "tasks/real/$task.toml" --checkpoint "$out/skil_10r/best.safetensors" --split test \
  --episodes 10 --episodes-per-instance 1 --max-steps 150 --out "$out/skil_10r/eval_test" \
  --overwrite "${lr[@]}"
