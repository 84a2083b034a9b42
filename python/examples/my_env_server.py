"""Serve your own gymnasium env to skil: slide a paper tile to the table's centre, seen from above.

Run: ``python examples/my_env_server.py --port 50051`` (``--help`` for the fault flags).
"""

import argparse
import sys

import gymnasium
import numpy as np

from skil_bridge.server import CameraFrame, CameraSpec, EnvServer, EnvSpec, Frame, cli

H, F, GOAL = 0.8, 60.0, np.array([0.0, 0.6])  # camera height (m), focal length (px), goal (m)
# 64×64, straight down from (0, 0.6, 0.8): camera x = base x, y = base −y, optical axis = −z.
CAMERA = CameraSpec(
    "top", 64, 64, (F, F, 31.5, 31.5), ((0, 0.6, H), (1, 0, 0, 0)), segmentation=True
)
SPEC = EnvSpec(
    task="slide",
    server="my_env_server 1.0",
    control_hz=10.0,
    max_steps=100,
    cameras=[CAMERA],
    action_low=[-1, -1],
    action_high=[1, 1],
    state_names=["x", "y"],
    segment_labels=[("tile", "")],  # segment id 1
    object_names=["tile"],
)


class Slide(gymnasium.Env):
    """An 8 cm tile on the table (z = 0) that moves 1 cm × action per step."""

    action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,))
    observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,))

    def reset(self, *, seed=None, options=None):
        """Place the tile at random; seeding self.np_random makes equal seeds equal episodes."""
        super().reset(seed=seed)
        self.xy = self.np_random.uniform([-0.15, 0.45], [0.15, 0.75])
        return self.xy.copy(), {}

    def step(self, action):
        """Move the tile; success within 1 cm of the goal."""
        self.xy = np.clip(self.xy + 0.01 * np.asarray(action), [-0.2, 0.4], [0.2, 0.8])
        distance = float(np.linalg.norm(self.xy - GOAL))
        return self.xy.copy(), -distance, False, False, {"success": distance < 0.01}


class SlideServer(EnvServer):
    """What skil needs beyond gymnasium: the description (SPEC) and the camera's images."""

    def observe(self) -> Frame:
        """Draw the tile where each pixel's ray meets the table; depth is the camera height."""
        v, u = np.mgrid[0:64, 0:64]
        x, y = (u - 31.5) / F * H, GOAL[1] - (v - 31.5) / F * H
        tile = (np.abs(x - self.env.xy[0]) < 0.04) & (np.abs(y - self.env.xy[1]) < 0.04)
        rgb = np.where(tile[..., None], [200, 60, 40], [150, 125, 100]).astype(np.uint8)
        pose = ((*self.env.xy, 0.0), (0, 0, 0, 1))
        images = CameraFrame(
            rgb, np.full((64, 64), H, np.float32), tile.astype(np.uint16), {1: pose}
        )
        return Frame([images], state=self.env.xy.tolist(), objects={"tile": pose})


if __name__ == "__main__":
    sys.exit(cli(lambda args: SlideServer(SPEC, Slide()), argparse.ArgumentParser()))
