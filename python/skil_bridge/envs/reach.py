"""A tiny MetaWorld-like reach task in pure numpy, served over EnvService (no MuJoCo needed).

A "hand" point moves by 0.01 m × action[:3] per step (action in [-1, 1]^4, MetaWorld's
semantics: action[3] is the gripper effort, +1 closes), clipped to the workspace box
x ∈ [-0.25, 0.25], y ∈ [0.45, 0.95], z ∈ [0.05, 0.6] (metres, robot base frame = world frame,
z up, the table top at z = 0). A target sphere lies on the table at a position drawn from the
reset seed; the train split has 3 target instances, the test split 2 (colour and radius).
Success: the hand is within 0.02 m of the target sphere's surface. 150 steps at 80 Hz.

One 64×64 pinhole camera (``CAMERA``) sees the table from the front side; RGB, depth (float32
metres along the optical axis) and segmentation (1 target, 2 hand) come from one per-pixel ray
cast against the table plane and the two spheres, so they agree pixel for pixel.

``python -m skil_bridge.envs.reach --port N [--hand-start x,y,z]`` serves it; ``--help`` lists
the fault-injection flags.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium
import numpy as np

from skil_bridge import __version__
from skil_bridge.geometry import (
    IDENTITY_QUATERNION,
    SAWYER_GRIPPER_DOWN,
    look_at,
    matrix_from_quaternion,
    quaternion_from_matrix,
)
from skil_bridge.server import (
    SPLIT_TEST,
    CameraFrame,
    CameraSpec,
    EnvServer,
    EnvSpec,
    Frame,
    InvalidArgument,
    StepOutcome,
    cli,
)

WORKSPACE_LOW = np.array([-0.25, 0.45, 0.05])
WORKSPACE_HIGH = np.array([0.25, 0.95, 0.6])
ACTION_SCALE = 0.01
MAX_STEPS = 150
CONTROL_HZ = 80.0
SUCCESS_DISTANCE = 0.02
HAND_RADIUS = 0.02
HAND_START = (0.0, 0.6, 0.2)
#: The Sawyer gripper's opening at 1.0 (skil's sawyer-sim URDF), metres.
GRIPPER_MAX_WIDTH = 0.08
#: Largest change of the gripper opening (0..1) per step.
GRIPPER_RATE = 0.2
#: Where the target's centre is drawn: x, y uniform in these ranges.
TARGET_X = (-0.2, 0.2)
TARGET_Y = (0.55, 0.9)
#: The table top: the plane z = 0 over this rectangle (MetaWorld's table).
TABLE_X = (-0.7, 0.7)
TABLE_Y = (0.2, 1.0)

#: skil's Sawyer TCP orientation with the gripper pointing down.
GRIPPER_DOWN_MATRIX = SAWYER_GRIPPER_DOWN
GRIPPER_DOWN = tuple(quaternion_from_matrix(GRIPPER_DOWN_MATRIX).tolist())


@dataclass(frozen=True)
class Target:
    """One target instance."""

    name: str
    colour: tuple[int, int, int]
    radius: float


TRAIN_TARGETS = (
    Target("red", (210, 40, 40), 0.03),
    Target("green", (40, 170, 60), 0.035),
    Target("blue", (40, 70, 210), 0.04),
)
TEST_TARGETS = (
    Target("yellow", (230, 200, 30), 0.025),
    Target("magenta", (200, 40, 190), 0.045),
)

# The camera: 64×64 pixels, in front of the table (y > 1) and to the right (x > 0), looking down
# at the middle of the workspace. fx = fy = 56 px gives a 59.5° field of view.
CAMERA_POSITION = (0.3, 1.1, 0.6)
CAMERA_LOOK_AT = (0.0, 0.7, 0.15)
CAMERA_ROTATION = look_at(CAMERA_POSITION, CAMERA_LOOK_AT)
CAMERA = CameraSpec(
    name="front",
    width=64,
    height=64,
    intrinsics=(56.0, 56.0, 31.5, 31.5),
    camera_to_base=(CAMERA_POSITION, tuple(quaternion_from_matrix(CAMERA_ROTATION).tolist())),
    segmentation=True,
)

_BACKGROUND = np.array([205, 215, 230], dtype=np.float64)
_TABLE = np.array([150, 125, 100], dtype=np.float64)
_HAND = np.array([175, 175, 185], dtype=np.float64)
_LIGHT = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])


def _sphere_hits(
    origin: np.ndarray, dirs: np.ndarray, centre: np.ndarray, radius: float
) -> np.ndarray:
    """Ray parameter of each ray's first hit with a sphere (inf where it misses)."""
    oc = origin - centre
    a = np.einsum("ij,ij->i", dirs, dirs)
    b = 2.0 * dirs @ oc
    c = oc @ oc - radius * radius
    disc = b * b - 4.0 * a * c
    t = np.full(len(dirs), np.inf)
    hit = disc >= 0.0
    root = np.sqrt(np.where(hit, disc, 0.0))
    near = (-b - root) / (2.0 * a)
    far = (-b + root) / (2.0 * a)
    t_hit = np.where(near > 1e-9, near, far)  # the camera inside a sphere sees its far side
    ok = hit & (t_hit > 1e-9)
    t[ok] = t_hit[ok]
    return t


def ray_cast(
    camera: CameraSpec,
    target_centre: np.ndarray,
    target: Target,
    hand: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render (rgb uint8 (H, W, 3), depth float32 (H, W) metres, segmentation uint16 (H, W)).

    Each pixel's ray is cast against the table plane and the two spheres; depth is the nearest
    hit's distance along the optical axis (0 where the ray hits nothing), segmentation 1 for the
    target, 2 for the hand, 0 for the table and the background.
    """
    fx, fy, cx, cy = camera.intrinsics
    position, quaternion = camera.camera_to_base
    origin = np.asarray(position, dtype=np.float64)
    rotation = matrix_from_quaternion(quaternion)
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    # Camera-frame directions with z = 1, so a hit's ray parameter is its depth.
    d_cam = np.stack([(u.ravel() - cx) / fx, (v.ravel() - cy) / fy, np.ones(u.size)], axis=1)
    dirs = d_cam @ rotation.T

    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = np.where(dirs[:, 2] < 0.0, -origin[2] / dirs[:, 2], np.inf)
    p = origin + np.where(np.isfinite(t_table), t_table, 0.0)[:, None] * dirs
    on_table = (
        np.isfinite(t_table)
        & (p[:, 0] >= TABLE_X[0])
        & (p[:, 0] <= TABLE_X[1])
        & (p[:, 1] >= TABLE_Y[0])
        & (p[:, 1] <= TABLE_Y[1])
    )
    t_table = np.where(on_table, t_table, np.inf)
    t_target = _sphere_hits(origin, dirs, target_centre, target.radius)
    t_hand = _sphere_hits(origin, dirs, hand, HAND_RADIUS)

    ts = np.stack([t_table, t_target, t_hand], axis=1)
    nearest = np.argmin(ts, axis=1)
    depth = ts[np.arange(len(ts)), nearest]
    hit = np.isfinite(depth)
    points = origin + np.where(hit, depth, 0.0)[:, None] * dirs

    rgb = np.tile(_BACKGROUND, (len(dirs), 1))
    table = hit & (nearest == 0)
    # A 0.1 m checkerboard, so the table has texture to match features on.
    checker = (np.floor(points[:, 0] / 0.1) + np.floor(points[:, 1] / 0.1)) % 2 == 0
    shade = np.where(checker, 1.0, 0.88)
    rgb[table] = _TABLE * (0.35 + 0.65 * _LIGHT[2]) * shade[table, None]
    for index, centre, radius, colour in (
        (1, target_centre, target.radius, np.asarray(target.colour, dtype=np.float64)),
        (2, hand, HAND_RADIUS, _HAND),
    ):
        mask = hit & (nearest == index)
        normals = (points[mask] - centre) / radius
        lambert = np.clip(normals @ _LIGHT, 0.0, 1.0)
        rgb[mask] = colour * (0.35 + 0.65 * lambert)[:, None]

    segmentation = np.where(hit & (nearest > 0), nearest, 0).astype(np.uint16)
    shape = (camera.height, camera.width)
    return (
        np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(*shape, 3),
        np.where(hit, depth, 0.0).astype(np.float32).reshape(shape),
        segmentation.reshape(shape),
    )


class ReachEnv(gymnasium.Env):
    """The reach task as a gymnasium env.

    Observation: [hand x, y, z, gripper opening 0..1, target x, y, z]. ``reset`` takes
    ``options={"split": 0 | 1, "instance": int | None}`` (instance modulo the split's count;
    None: drawn from the seed). ``info["success"]`` and ``info["distance"]`` (hand to the
    target's surface, metres) come with every step.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, hand_start: Sequence[float] = HAND_START, render_mode: str | None = None):
        start = np.asarray(hand_start, dtype=np.float64)
        if start.shape != (3,) or np.any(start < WORKSPACE_LOW) or np.any(start > WORKSPACE_HIGH):
            raise ValueError(
                f"hand start {start.tolist()} is not in the workspace "
                f"{WORKSPACE_LOW.tolist()}..{WORKSPACE_HIGH.tolist()}"
            )
        self.hand_start = start
        self.render_mode = render_mode
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, shape=(7,))
        self.hand = start.copy()
        self.opening = 1.0
        self.target = TRAIN_TARGETS[0]
        self.target_centre = np.array([0.0, 0.7, TRAIN_TARGETS[0].radius])
        self.steps = 0

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.hand, [self.opening], self.target_centre])

    def distance(self) -> float:
        """Distance from the hand point to the target sphere's surface, metres (≥ 0)."""
        gap = np.linalg.norm(self.hand - self.target_centre) - self.target.radius
        return float(max(gap, 0.0))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Place the target from ``seed`` (``numpy.random.default_rng``), the hand at its start."""
        super().reset(seed=seed)
        options = options or {}
        targets = TEST_TARGETS if options.get("split", 0) == SPLIT_TEST else TRAIN_TARGETS
        rng = np.random.default_rng(seed)
        x = rng.uniform(*TARGET_X)
        y = rng.uniform(*TARGET_Y)
        instance = options.get("instance")
        index = int(rng.integers(len(targets))) if instance is None else instance % len(targets)
        self.target = targets[index]
        self.target_centre = np.array([x, y, self.target.radius])
        self.hand = self.hand_start.copy()
        self.opening = 1.0
        self.steps = 0
        return self._obs(), {"success": self.distance() <= SUCCESS_DISTANCE, "instance": index}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the hand by 0.01 m × action[:3] (clipped to the workspace) and the gripper."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.hand = np.clip(self.hand + ACTION_SCALE * a[:3], WORKSPACE_LOW, WORKSPACE_HIGH)
        goal = (1.0 - a[3]) / 2.0  # MetaWorld: +1 closes the gripper
        self.opening += float(np.clip(goal - self.opening, -GRIPPER_RATE, GRIPPER_RATE))
        self.steps += 1
        distance = self.distance()
        info = {"success": distance <= SUCCESS_DISTANCE, "distance": distance}
        return self._obs(), -distance, False, self.steps >= MAX_STEPS, info

    def render_images(
        self, camera: CameraSpec = CAMERA
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB, depth and segmentation of ``camera`` (see ``ray_cast``)."""
        return ray_cast(camera, self.target_centre, self.target, self.hand)

    def render(self) -> np.ndarray:
        """The camera's RGB image."""
        return self.render_images()[0]

    def expert_action(self) -> np.ndarray:
        """Proportional move towards a point 0.01 m above the target's top, gripper open."""
        goal = self.target_centre + np.array([0.0, 0.0, self.target.radius + 0.01])
        move = np.clip(25.0 * (goal - self.hand), -1.0, 1.0)
        return np.concatenate([move, [-1.0]]).astype(np.float32)


def reach_spec() -> EnvSpec:
    """The reach env's description."""
    return EnvSpec(
        task="reach",
        server=f"skil_bridge.envs.reach {__version__}",
        control_hz=CONTROL_HZ,
        max_steps=MAX_STEPS,
        cameras=[CAMERA],
        action_low=[-1.0] * 4,
        action_high=[1.0] * 4,
        action_names=["dx", "dy", "dz", "grip"],
        state_names=["hand_x", "hand_y", "hand_z", "gripper_opening"],
        segment_labels=[("target", ""), ("hand", "")],
        train_instances=len(TRAIN_TARGETS),
        test_instances=len(TEST_TARGETS),
        has_expert=True,
        object_names=["target"],
    )


class ReachServer(EnvServer):
    """EnvService around ``ReachEnv``."""

    def __init__(self, hand_start: Sequence[float] = HAND_START):
        super().__init__(reach_spec(), ReachEnv(hand_start))

    def reset(self, seed: int, split: int, instance: int | None, situation: int) -> None:
        """Reset the env; only situation 0 (the table has no distractors or backgrounds)."""
        if situation != 0:
            raise InvalidArgument(
                f"ResetRequest.situation = {situation}: the reach env has no distractors or "
                "background changes (only situation 0)"
            )
        self.last_obs, self.last_info = self.env.reset(
            seed=seed, options={"split": split, "instance": instance}
        )

    def step(self, action: np.ndarray, joint_targets: np.ndarray) -> StepOutcome:
        """Step the env; the message names the distance left."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.last_obs, self.last_info = obs, info
        return StepOutcome(
            reward=reward,
            success=info["success"],
            terminated=terminated,
            truncated=truncated,
            message=f"distance to the target {info['distance']:.4f} m",
        )

    def observe(self) -> Frame:
        """RGB-D + segmentation of the camera, the hand as TCP, the target's pose."""
        env: ReachEnv = self.env
        rgb, depth, segmentation = env.render_images()
        hand = (env.hand.tolist(), GRIPPER_DOWN)
        target = (env.target_centre.tolist(), IDENTITY_QUATERNION)
        return Frame(
            cameras=[CameraFrame(rgb, depth, segmentation, segment_poses={1: target, 2: hand})],
            tcp_pose=hand,
            gripper_width=GRIPPER_MAX_WIDTH * env.opening,
            state=[*env.hand.tolist(), env.opening],
            objects={"target": target},
        )

    def expert_action(self) -> np.ndarray:
        """The scripted expert (``ReachEnv.expert_action``)."""
        return self.env.expert_action()


def _hand_start(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected x,y,z in metres") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 3 values x,y,z")
    return values  # type: ignore[return-value]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m skil_bridge.envs.reach --port N``."""
    parser = argparse.ArgumentParser(
        prog="python -m skil_bridge.envs.reach",
        description="Serve the numpy reach env (a MetaWorld-like test task) over EnvService.",
    )
    parser.add_argument(
        "--hand-start",
        type=_hand_start,
        default=HAND_START,
        metavar="X,Y,Z",
        help="the hand's position at every reset, metres (default: 0,0.6,0.2)",
    )

    def build(args: argparse.Namespace) -> EnvServer:
        try:
            return ReachServer(args.hand_start)
        except ValueError as error:
            parser.error(str(error))

    return cli(build, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
