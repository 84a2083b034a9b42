#!/bin/bash
# The runs of docs/results/learning_quality.md, in order. Release build (`cargo build --release
# -p skil`); about 5 h on 2 cores. Reports go under $OUT.
set -euo pipefail
SKIL=${SKIL:-target/release/skil}
OUT=${OUT:-runs/learning_quality}
D=$OUT/pick_mouse
R="--reference $D/data/reference.safetensors"
T=tasks/real/pick_mouse.toml
G=tasks/diagnostics

# One dataset and reference (with ground-truth anchors) for every pick_mouse run.
$SKIL collect $T --episodes 20 --out $D/data
$SKIL reference $T --dataset $D/data

# 2. Keypoint accuracy, backbone at 224² and 448².
$SKIL keypoints $T --dataset $D/data --accuracy --out $OUT/pick_mouse_keypoint_accuracy_224.md
$SKIL reference $G/pick_mouse_448.toml --dataset $D/data --out $D/ref448
$SKIL keypoints $G/pick_mouse_448.toml --dataset $D/data --reference $D/ref448/reference.safetensors \
    --accuracy --out $OUT/pick_mouse_keypoint_accuracy_448.md

# 1, 6. Policies on the same dataset: ground truth at 1e-4 and 1e-3, matched at 1e-3.
for spec in pick_mouse_ground_truth pick_mouse_ground_truth_lr pick_mouse_lr; do
    $SKIL train $G/$spec.toml --dataset $D/data --out $D/$spec --max-steps 3000
    $SKIL eval $G/$spec.toml --checkpoint $D/$spec/best.safetensors $R --split train \
        --episodes 10 --max-steps 150 --out $D/$spec/eval_train
    # 5. Open loop: every frame of 4 demonstrations, and the first frame of all 20.
    $SKIL replay $G/$spec.toml --checkpoint $D/$spec/best.safetensors --dataset $D/data --episodes 4
    $SKIL replay $G/$spec.toml --checkpoint $D/$spec/best.safetensors --dataset $D/data --frames 1 \
        --out $D/$spec/replay_start.md
done
for spec in pick_mouse_lr pick_mouse_ground_truth_lr; do
    $SKIL eval $G/$spec.toml --checkpoint $D/$spec/best.safetensors $R --split test \
        --episodes 10 --episodes-per-instance 1 --max-steps 150 --out $D/$spec/eval_test
done

# The ground-truth policy's failure, recorded and drawn with the matched keypoints.
$SKIL eval $G/pick_mouse_ground_truth.toml --checkpoint $D/pick_mouse_ground_truth/best.safetensors $R \
    --split train --episodes 1 --seed 0 --max-steps 90 --record $D/rollout_gt --out $D/rollout_gt_eval
$SKIL keypoints $T --dataset $D/rollout_gt $R --episode 0 --out $D/rollout_gt/keypoints.gif

# 6. Noise-injected demonstrations (their own dataset).
A=$G/pick_mouse_ground_truth_dart.toml
$SKIL collect $A --episodes 20 --out $OUT/pick_mouse_dart/data
$SKIL reference $A --dataset $OUT/pick_mouse_dart/data
$SKIL train $A --dataset $OUT/pick_mouse_dart/data --out $OUT/pick_mouse_dart/policy --max-steps 3000
$SKIL eval $A --checkpoint $OUT/pick_mouse_dart/policy/best.safetensors \
    --reference $OUT/pick_mouse_dart/data/reference.safetensors --split train --episodes 10 \
    --max-steps 150 --out $OUT/pick_mouse_dart/eval_train

# grasp_cup_wall at 1e-3.
W=$OUT/grasp_cup_wall
$SKIL collect tasks/real/grasp_cup_wall.toml --episodes 20 --out $W/data
$SKIL reference $G/grasp_cup_wall_lr.toml --dataset $W/data
$SKIL train $G/grasp_cup_wall_lr.toml --dataset $W/data --out $W/policy_lr --max-steps 3000
$SKIL eval $G/grasp_cup_wall_lr.toml --checkpoint $W/policy_lr/best.safetensors \
    --reference $W/data/reference.safetensors --split test --episodes 10 --episodes-per-instance 1 \
    --out $W/eval_lr_test

# 7. Positions relative to the hand (matched and ground truth), the guard stopping at its margin,
# noise-injected demonstrations with relative positions, and grasp_cup_wall.
for spec in pick_mouse_ground_truth_tcp pick_mouse_tcp; do
    $SKIL train $G/$spec.toml --dataset $D/data --out $D/$spec --max-steps 3000
    $SKIL eval $G/$spec.toml --checkpoint $D/$spec/best.safetensors $R --split train \
        --episodes 10 --max-steps 150 --out $D/$spec/eval_train
    $SKIL eval $G/$spec.toml --checkpoint $D/$spec/best.safetensors $R --split test \
        --episodes 10 --episodes-per-instance 1 --max-steps 150 --out $D/$spec/eval_test
done
$SKIL replay $G/pick_mouse_ground_truth_tcp.toml --checkpoint $D/pick_mouse_ground_truth_tcp/best.safetensors \
    --dataset $D/data --episodes 4
$SKIL replay $G/pick_mouse_ground_truth_tcp.toml --checkpoint $D/pick_mouse_ground_truth_tcp/best.safetensors \
    --dataset $D/data --frames 1
# The same checkpoint with [safety] stop_before_collision (an evaluation-time change).
for split in train test; do
    $SKIL eval $G/pick_mouse_tcp_stop.toml --checkpoint $D/pick_mouse_tcp/best.safetensors $R \
        --allow-spec-change --split $split --episodes 10 --episodes-per-instance $([ $split = test ] && echo 1 || echo 5) \
        --max-steps 150 --out $D/pick_mouse_tcp/stop_$split
done
# The failure picture: one failed episode recorded, its matched keypoints drawn.
$SKIL eval $G/pick_mouse_tcp.toml --checkpoint $D/pick_mouse_tcp/best.safetensors $R --split train \
    --episodes 1 --seed 10002 --max-steps 60 --record $D/rollout_tcp --out $D/rollout_tcp_eval
$SKIL keypoints $T --dataset $D/rollout_tcp $R --episode 0 --out $D/rollout_tcp/keypoints.gif
A=$G/pick_mouse_ground_truth_tcp_dart.toml
$SKIL collect $A --episodes 20 --out $OUT/pick_mouse_tcp_dart/data
$SKIL reference $A --dataset $OUT/pick_mouse_tcp_dart/data
$SKIL train $A --dataset $OUT/pick_mouse_tcp_dart/data --out $OUT/pick_mouse_tcp_dart/policy --max-steps 3000
$SKIL eval $A --checkpoint $OUT/pick_mouse_tcp_dart/policy/best.safetensors \
    --reference $OUT/pick_mouse_tcp_dart/data/reference.safetensors --split train --episodes 10 \
    --max-steps 150 --out $OUT/pick_mouse_tcp_dart/eval_train
$SKIL reference $G/grasp_cup_wall_tcp.toml --dataset $W/data --out $W/ref_tcp
$SKIL train $G/grasp_cup_wall_tcp.toml --dataset $W/data --out $W/policy_tcp --max-steps 3000
$SKIL eval $G/grasp_cup_wall_tcp.toml --checkpoint $W/policy_tcp/best.safetensors \
    --reference $W/ref_tcp/reference.safetensors --split test --episodes 10 --episodes-per-instance 1 \
    --out $W/eval_tcp_test

# 8. A dataset collected after experiment 7's simulator fix; the TCP-relative policy on it, the
# closing positions of its recorded episodes, mouse-only keypoints, a 448² camera, 1000 epochs.
# (The runtime comparison before/after the gripper change needs a build from before it.)
E=$OUT/pick_mouse_8
RE="--reference $E/data/reference.safetensors"
TCP=$G/pick_mouse_tcp.toml
$SKIL collect $T --episodes 20 --out $E/data
$SKIL reference $T --dataset $E/data
$SKIL train $TCP --dataset $E/data --out $E/tcp --max-steps 3000
$SKIL eval $TCP --checkpoint $E/tcp/best.safetensors $RE --split train --episodes 10 --max-steps 150 \
    --record $E/tcp/rec_train --out $E/tcp/eval_train
$SKIL eval $TCP --checkpoint $E/tcp/best.safetensors $RE --split test --episodes 10 \
    --episodes-per-instance 1 --max-steps 150 --out $E/tcp/eval_test
python3 docs/results/learning_quality_closing.py $E/tcp/rec_train
# The failure picture and its keypoint accuracy: train seed 10000, recorded alone.
$SKIL eval $TCP --checkpoint $E/tcp/best.safetensors $RE --split train --episodes 1 --seed 10000 \
    --max-steps 150 --record $E/rec10000 --out $E/rec10000_eval
$SKIL keypoints $T --dataset $E/rec10000 $RE --episode 0 --out $E/rec10000/keypoints.gif
$SKIL keypoints $T --dataset $E/rec10000 $RE --accuracy --out $E/rec10000/accuracy.md
# Keypoints of their own (a reference on the same image), trained and evaluated as above, the
# train episodes recorded: every keypoint on the mouse; 16 on the mouse and 4 on the mat by hand.
own_keypoints() { # SPEC NAME
    local ref="--reference $E/$2/ref/reference.safetensors"
    $SKIL reference $1 --dataset $E/data --out $E/$2/ref
    $SKIL train $1 --dataset $E/data $ref --out $E/$2/policy --max-steps 3000
    $SKIL eval $1 --checkpoint $E/$2/policy/best.safetensors $ref --split train --episodes 10 \
        --max-steps 150 --record $E/$2/rec_train --out $E/$2/eval_train
    $SKIL eval $1 --checkpoint $E/$2/policy/best.safetensors $ref --split test --episodes 10 \
        --episodes-per-instance 1 --max-steps 150 --out $E/$2/eval_test
    python3 docs/results/learning_quality_closing.py $E/$2/rec_train
}
own_keypoints $G/pick_mouse_tcp_mouse_mask.toml mouse_mask
own_keypoints $G/pick_mouse_tcp_mouse16_mat4.toml m16
# The camera at 448².
C=$G/pick_mouse_camera448.toml
$SKIL collect $C --episodes 20 --out $OUT/pick_mouse_448/data
$SKIL reference $C --dataset $OUT/pick_mouse_448/data
$SKIL keypoints $C --dataset $OUT/pick_mouse_448/data --accuracy --out $OUT/pick_mouse_448/accuracy.md
# 1000 epochs at the paper's learning rate; its best and last checkpoints.
L="--set policy.train.lr=1e-4 --set policy.train.epochs=1000"
$SKIL train $TCP $L --dataset $E/data --out $E/tcp1000
for c in best last; do
    $SKIL eval $TCP $L --checkpoint $E/tcp1000/$c.safetensors $RE --split train --episodes 10 \
        --max-steps 150 --out $E/tcp1000/eval_train_$c
    $SKIL eval $TCP $L --checkpoint $E/tcp1000/$c.safetensors $RE --split test --episodes 10 \
        --episodes-per-instance 1 --max-steps 150 --out $E/tcp1000/eval_test_$c
done
