#!/usr/bin/env bash
# The A/B of docs/results/performance.md, "Evaluation episodes at a time": one trained
# checkpoint evaluated with one and with two workers (`skil eval --workers`), ROUNDS times in
# turn so that a drift of the machine's speed shows in both columns, wall time and peak memory
# from /usr/bin/time. The reports of the two must list the same episodes.
#
# Run from the repository root on an otherwise idle machine, after `skil run
# tasks/metaworld/button_press.toml --out RUN` (or with CKPT pointing at any checkpoint of SPEC):
#     CKPT=RUN/data/policy/best.safetensors bash docs/results/eval_workers.sh [ROUNDS]
set -euo pipefail

ROUNDS=${1:-2}
SKIL=${SKIL:-target/release/skil}
SPEC=${SPEC:-tasks/metaworld/button_press.toml}
EPISODES=${EPISODES:-10}
CKPT=${CKPT:?the checkpoint to evaluate (CKPT=…/best.safetensors)}
OUT=${OUT:-runs/eval_workers}
mkdir -p "$OUT"

for round in $(seq 1 "$ROUNDS"); do
    for workers in 1 2; do
        dir="$OUT/w$workers-r$round"
        /usr/bin/time -f "workers $workers round $round: %e s, peak %M KB" \
            "$SKIL" eval "$SPEC" --checkpoint "$CKPT" --split test --episodes "$EPISODES" \
            --workers "$workers" --out "$dir" --overwrite 2>&1 | grep "^workers" | tee -a "$OUT/times.log"
    done
    # The same episodes, whichever the number of workers.
    python3 -c "import json,sys; a,b=(json.load(open(f'$OUT/w{w}-r$round/report.json'))['episodes'] for w in (1,2)); sys.exit(a!=b)" \
        || { echo "round $round: the episodes differ between 1 and 2 workers" >&2; exit 1; }
done
cat "$OUT/times.log"
