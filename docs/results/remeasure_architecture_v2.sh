#!/bin/sh
# Re-measures README's two headline figures (docs/results/architecture_v2.md), from the
# repository root. About 1 h 45 min on 2 cores that nothing else uses.
set -eu
cargo build --release -p skil
skil=target/release/skil
$skil run tasks/metaworld/button_press.toml --eval-episodes 50
$skil run tasks/real/grasp_cup_handle.toml --max-steps 3000 --eval-episodes 50
$skil eval tasks/real/grasp_cup_handle.toml \
    --checkpoint runs/grasp_cup_handle/data/policy/best.safetensors \
    --split train --episodes 10 --out runs/grasp_cup_handle/eval_train
