#!/usr/bin/env bash
# Side-by-side timings of docs/results/performance.md, in one sitting: the criterion benches of
# the DINOv2 backbone (with the machine's matmul rate) and of the SKIL policy (the CPU preset at
# batch 64, the paper preset at batch 256), each followed by its twin outside burn (onnxruntime
# on the same ViT-S/14 graph, PyTorch on the same network), ROUNDS times in turn, so that a drift of the machine's speed over the sitting shows in every
# column instead of in one ratio. Logs go to docs/results/performance_runs/.
#
# Needs: python3 -m pip install onnxruntime onnx numpy torch (PyPI's torch is a CUDA build; it
# runs on the CPU). Run from the repository root on an otherwise idle machine:
#     bash docs/results/performance.sh [ROUNDS]
set -euo pipefail

ROUNDS=${1:-3}
THREADS=${THREADS:-2}
OUT=${OUT:-docs/results/performance_runs}
mkdir -p "$OUT"
export SKIL_BENCH_THREADS=$THREADS RAYON_NUM_THREADS=$THREADS

cargo bench -p skil-backbone-dinov2 --bench vit --no-run
cargo bench -p skil-policy-skil --bench inference --no-run

# The criterion median of each bench in a log, as "name: median".
medians() {
    awk '/^[a-z].*(threads|batch)/ { name = $0 }
         /time:/ { print name ": " $4 " " $5 }' "$1"
}

for round in $(seq 1 "$ROUNDS"); do
    echo "== round $round"
    cargo bench -p skil-backbone-dinov2 --bench vit -- "forward|matmul" \
        --warm-up-time 2 --measurement-time 10 --noplot > "$OUT/vit_$round.log" 2>&1
    medians "$OUT/vit_$round.log"
    python3 plugins/backbone-dinov2/scripts/bench_onnxruntime.py --threads "$THREADS" \
        --runs 30 | tee "$OUT/onnxruntime_$round.log"
    cargo bench -p skil-policy-skil --bench inference -- "2 threads|training step" \
        --warm-up-time 2 --measurement-time 10 --noplot > "$OUT/policy_$round.log" 2>&1
    medians "$OUT/policy_$round.log"
    python3 plugins/policy-skil/scripts/bench_torch.py --threads "$THREADS" --iters 50 \
        | tee "$OUT/torch_$round.log"
    python3 plugins/policy-skil/scripts/bench_torch.py --threads "$THREADS" --iters 10 \
        --preset paper --batch 256 | tail -1 | tee "$OUT/torch_paper_$round.log"
done
