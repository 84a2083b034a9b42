#!/usr/bin/env bash
# Human demonstrations in the simulator: for each task, 20 expert attempts by the spec's robot
# and 20 by the human hand (seeds 0–19, training instances, situation 0), with failures kept so
# the expert's success rate is measured; then the per-episode frame counts of both.
# Usage: docs/results/human_demonstrations.sh [OUT_DIR]   (about 13 minutes on 2 cores; SKIL=path
# to use another binary)
set -euo pipefail
out=${1:-/tmp/skil-human-demos}
skil=${SKIL:-target/release/skil}
for task in real/pick_mouse real/grasp_cup_handle real/grasp_cup_wall metaworld/button_press dexart/laptop; do
  name=$(basename "$task")
  for who in robot human; do
    "$skil" collect "tasks/$task.toml" --embodiment "$who" --episodes 20 --keep-failures \
      --out "$out/$name-$who" --overwrite 2>/dev/null | grep "episodes written"
  done
done
python3 - "$out" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
print("| task | embodiment | expert success | frames per episode (min / mean / max) |")
print("|---|---|---|---|")
for d in sorted(out.iterdir()):
    meta = json.loads((d / "meta.json").read_text())
    eps = meta["episodes"]
    ok = sum(e["success"] for e in eps)
    frames = [e["frames"] for e in eps if e["success"]] or [0]
    task, who = d.name.rsplit("-", 1)
    print(f"| {task} | {who} | {ok}/{len(eps)} | {min(frames)} / {sum(frames) / len(frames):.1f} / {max(frames)} |")
PY

# Trajectory labels on human videos: 6 human episodes of pick_mouse and grasp_cup_handle, the
# reference from the first, then the ground-truth tracker and lucas-kanade (defaults) against it
# (about 10 minutes), and the figures.
for task in pick_mouse grasp_cup_handle; do
  d=$out/tracks-$task
  "$skil" collect "tasks/real/$task.toml" --embodiment human --episodes 6 --out "$d" --overwrite \
    2>/dev/null | grep "episodes written"
  "$skil" reference "tasks/real/$task.toml" --dataset "$d" | tail -1
  "$skil" track "tasks/real/$task.toml" --dataset "$d" --tracker ground-truth --accuracy | tail -1
  "$skil" track "tasks/real/$task.toml" --dataset "$d" --accuracy | grep '^| all\|^| moving'
done
python3 docs/results/tracking_figure.py "$out/tracks-pick_mouse" --episode 0 \
  --frames 0,25,40,55,70 --out docs/results/tracking_human_pick_mouse.png
python3 docs/results/tracking_figure.py "$out/tracks-grasp_cup_handle" --episode 0 \
  --frames 0,25,45,60,81 --out docs/results/tracking_human_grasp_cup_handle.png
