#!/bin/bash
# The runs of docs/results/compare.md. Release build (`cargo build --release -p skil`); reports
# go under $OUT. The button_press part takes about 1 h 20 min on 2 cores.
set -euo pipefail
SKIL=${SKIL:-target/release/skil}
OUT=${OUT:-runs/compare}
B=$OUT/button_press

# button_press, 10 demonstrations, one dataset for all three policies.
$SKIL collect tasks/metaworld/button_press.toml --episodes 10 --out $B/data
$SKIL train tasks/baselines/button_press_dp.toml --dataset $B/data --out $B/dp
$SKIL eval tasks/baselines/button_press_dp.toml --checkpoint $B/dp/best.safetensors \
    --episodes 50 --split test --out $B/dp/eval
$SKIL train tasks/baselines/button_press_dp3.toml --dataset $B/data --out $B/dp3
$SKIL eval tasks/baselines/button_press_dp3.toml --checkpoint $B/dp3/best.safetensors \
    --episodes 50 --split test --out $B/dp3/eval
$SKIL reference tasks/metaworld/button_press.toml --dataset $B/data
$SKIL train tasks/metaworld/button_press.toml --dataset $B/data --out $B/skil
$SKIL eval tasks/metaworld/button_press.toml --checkpoint $B/skil/best.safetensors \
    --reference $B/data/reference.safetensors --episodes 50 --split test --out $B/skil/eval

# grasp_cup_handle, 20 demonstrations, the unseen cups, situation 0, the bar's 3000 steps
# (about 1 h 05 min on 2 cores).
$SKIL compare tasks/real/grasp_cup_handle.toml --policies skil,dp,dp3 --max-steps 3000 \
    --episodes 50 --out $OUT/grasp_cup_handle

# Not run yet (hours on 2 cores): the situations and pick_mouse.
# $SKIL compare tasks/real/grasp_cup_handle.toml --policies skil,dp,dp3 --max-steps 3000 \
#     --situations 0,1,2,3 --episodes 50 --out $OUT/grasp_cup_handle
# $SKIL compare tasks/real/pick_mouse.toml --policies skil,dp,dp3 --episodes 10 \
#     --episodes-per-instance 1 --out $OUT/pick_mouse
