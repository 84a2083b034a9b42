"""Where the hand closed in each episode of a recorded pick_mouse evaluation.

For every episode of a dataset written by `skil eval --record DIR`: the first tick at which the
policy commands the gripper closed, the TCP's height and horizontal offset from the mouse there
(the simulator's segment pose of `mouse.shell`), how many ticks later the fingers moved
(negative when an earlier command already asked for a partly closed width), and how high the
mouse was lifted; then the median offset over the episodes.

    python3 docs/results/learning_quality_closing.py RECORDED_DIR [MORE_DIRS ...]

State and action layout of the Franka tasks: TCP position (3), orientation (4), gripper width (1).
"""

import argparse
import json
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file

# A commanded width below this is a close command (open is 0.08 m).
CLOSED_WIDTH = 0.04
# A measured width below this means the fingers have started to move.
MOVING_WIDTH = 0.07
# A lift above this counts as the mouse carried.
LIFTED = 0.05


def episode_rows(root: Path):
    """One row per episode: (index, tick, height, offset xy, offset, lifted, lag)."""
    meta = json.loads((root / "meta.json").read_text())
    for ep in meta["episodes"]:
        data = load_file(str(root / ep["file"]))
        state, action, pose = data["state"], data["action"], data["segment_pose"]
        labels = [f"{lab['object']}.{lab['part']}" for lab in ep["labels"]]
        mouse = labels.index("mouse.shell")
        lifted = float(pose[:, mouse, 2].max() - pose[0, mouse, 2])
        close = np.nonzero(action[:, 7] < CLOSED_WIDTH)[0]
        if len(close) == 0:
            yield ep["index"], None, None, None, None, lifted, None
            continue
        t = int(close[0])
        offset = state[t, :2] - pose[t, mouse, :2]
        moving = np.nonzero(state[:, 7] < MOVING_WIDTH)[0]
        lag = int(moving[0]) - t if len(moving) else None
        yield (
            ep["index"],
            t,
            float(state[t, 2]),
            offset,
            float(np.linalg.norm(offset)),
            lifted,
            lag,
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "dirs", nargs="+", type=Path, help="datasets of `skil eval --record`"
    )
    args = parser.parse_args()
    for root in args.dirs:
        print(f"# {root}")
        offsets, lifted = [], 0
        for index, t, z, xy, dist, lift, lag in episode_rows(root):
            lifted += lift > LIFTED
            if t is None:
                print(
                    f"episode {index}: never commanded a close; mouse lifted {lift:.3f} m"
                )
                continue
            offsets.append(dist)
            print(
                f"episode {index}: closes at tick {t}, TCP {z:.3f} m high, "
                f"({xy[0]:+.3f}, {xy[1]:+.3f}) m = {dist:.3f} m from the mouse; "
                f"fingers move {lag} ticks later; mouse lifted {lift:.3f} m"
            )
        if offsets:
            d = np.array(offsets)
            print(
                f"median distance at closing {1000 * np.median(d):.0f} mm, "
                f"within 2 cm {(d < 0.02).sum()}/{len(d)}, lifted > 5 cm {lifted}"
            )


if __name__ == "__main__":
    main()
