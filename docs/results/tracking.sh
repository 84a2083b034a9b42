#!/usr/bin/env bash
# Reruns the measurements of tracking.md: 6 expert episodes of pick_mouse and of
# grasp_cup_handle, the reference from episode 0, then `skil track --accuracy` with each setting
# (the tracks of a tracker's last run stay in DIR/tracks/<tracker>.safetensors, so the
# defaults run last). SKIL=target/release/skil to use another binary; about 35 min on 2 cores.
set -euo pipefail
SKIL=${SKIL:-skil}
OUT=${1:-runs/tracking}
track() { # spec data report-name settings...
    local spec=$1 data=$2 name=$3
    shift 3
    local sets=()
    for s in "$@"; do sets+=(--set "tracker.params.$s"); done
    "$SKIL" track "$spec" --dataset "$data" --accuracy --set 'tracker.plugin="lucas-kanade"' \
        "${sets[@]}" --out "$data/tracks/$name.md" | grep '^| all\|^| moving'
}
for task in pick_mouse grasp_cup_handle; do
    spec=tasks/real/$task.toml
    data=$OUT/$task
    [ -f "$data/meta.json" ] || "$SKIL" collect "$spec" --episodes 6 --out "$data"
    [ -f "$data/reference.safetensors" ] || "$SKIL" reference "$spec" --dataset "$data"
    "$SKIL" track "$spec" --dataset "$data" --tracker ground-truth --accuracy
    # Without features, around max_change = 0.03.
    for s in window=9 window=13 window=21 window=31 max_change=0.015 max_change=0.1 \
        forward_backward=2.0; do
        echo "$task $s features=false"
        track "$spec" "$data" "lk_$s" features=false max_change=0.03 "$s"
    done
    for s in similarity=0.5 similarity=0.7; do
        echo "$task $s features=true"
        track "$spec" "$data" "lk_$s" features=true max_change=0.03 "$s"
    done
    for mc in 0.04 0.06; do
        for f in false true; do
            echo "$task max_change=$mc features=$f"
            track "$spec" "$data" "lk_mc${mc}_f$f" "features=$f" "max_change=$mc"
        done
    done
    "$SKIL" track "$spec" --dataset "$data" --accuracy
    python3 docs/results/tracking_figure.py "$data" --episode 0 --out "$OUT/$task.png"
done
