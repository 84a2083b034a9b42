"""MetaWorld v3 tasks over EnvService, with RGB, metric depth and per-body segmentation.

``python -m skil_bridge.metaworld --task button-press-v3 --port N [--camera corner] [--size 128]``

What the server reports (every pose in MetaWorld's world frame, which is the Sawyer's base frame
that skil's ``sawyer-sim`` robot uses):

- **Camera**: one fixed MuJoCo camera of the model (default ``corner``), rendered offscreen at
  ``size``×``size`` (MUJOCO_GL=egl, falling back to osmesa when EGL cannot start). Intrinsics
  from the camera's ``fovy``: fy = fx = (size / 2) / tan(fovy / 2), cx = cy = (size − 1) / 2.
  ``camera_to_base`` is ``cam_xpos`` with ``cam_xmat`` turned from MuJoCo's camera axes (looking
  along −z, y up) to OpenCV's (z forward, y down). MetaWorld's ``corner`` camera is mounted
  upside down (its xyaxes put image-up towards the floor); with ``upright`` (the default) such
  a camera's images are rotated by 180° and its frame by 180° about the optical axis, which
  keeps projection and pose exact and shows the table the right way up.
- **Depth**: float32 metres along the optical axis, from MuJoCo's depth buffer
  (``z = near / (1 − d (1 − near / far))``, near/far = ``znear``/``zfar`` × the model's extent);
  0 where no geometry was drawn. It comes from the segmentation pass, so depth and segment ids
  agree pixel for pixel (that pass is not antialiased; RGB is).
- **Segmentation**: one segment per MuJoCo body that has visible geoms (geom groups 0–2),
  labelled object = the body's top-level ancestor under the world body, part = the body's
  name; geoms of the world body itself (the floor) are ("world", "world"). Site markers are
  not drawn. For button-press the button box is object ``box`` (parts ``buttonbox``,
  ``button``), the robot is ``base``, the table ``tablelink``; ``task_objects`` lists each
  task's objects.
- **Robot**: the Sawyer's joints right_j0..right_j6, r_close, l_close (skil's Sawyer URDF
  names) with velocities; ``tcp_pose`` = the ``hand`` body's position (MetaWorld's hand
  position, obs[0:3]) with its orientation expressed in skil's TCP axes (z down, x along
  base −y when the hand is level, as MetaWorld's mocap holds it); ``gripper_width`` = the gap
  between the finger pads, metres; ``state`` = MetaWorld's obs[0:4] (hand x, y, z and the
  gripper distance 0..1).
- **Objects**: the pose of each task object's top-level body.
- **Expert**: MetaWorld's scripted policy for the task (``metaworld.policies``), reading
  MetaWorld's observation with the goal position filled in (ML1 hides it from the policy's
  input, and box-close, soccer and hammer steer by it).
- **Success / reward / limit**: ``info["success"]``, the env's reward, ``max_path_length``
  (500) as max_steps; MuJoCo instability ends the episode (terminated, with a message).
- **Splits**: ``metaworld.ML1(task, seed=benchmark_seed)``: train = its 50 train tasks, test =
  its 50 test tasks (object and goal placements drawn from the same ranges with numpy seeds
  ``benchmark_seed`` and ``benchmark_seed + 1``); ``instance`` indexes them (modulo 50), and
  without one the task is drawn from the reset seed. Equal seeds give equal episodes. Only
  situation 0.
"""

from __future__ import annotations

import os
import subprocess
import sys


def _select_gl_backend() -> str:
    """Set MUJOCO_GL before mujoco is imported.

    Keeps the user's choice, else picks EGL if a context starts in a subprocess, else osmesa.
    """
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        return chosen
    probe = "from mujoco.egl import GLContext\nc = GLContext(8, 8)\nc.make_current()\nc.free()\n"
    env = dict(os.environ, MUJOCO_GL="egl", PYOPENGL_PLATFORM="egl")
    try:
        ok = (
            subprocess.run(
                [sys.executable, "-c", probe], env=env, capture_output=True, timeout=60
            ).returncode
            == 0
        )
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    backend = "egl" if ok else "osmesa"
    os.environ["MUJOCO_GL"] = backend
    if backend == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return backend


GL_BACKEND = _select_gl_backend()

# ruff: noqa: E402  (the imports below must follow the backend choice)
import argparse
import atexit
import importlib.metadata
import threading
from collections.abc import Sequence
from typing import Any

import metaworld
import metaworld.policies
import mujoco
import numpy as np

from skil_bridge import __version__
from skil_bridge.geometry import (
    MUJOCO_TO_OPENCV,
    SAWYER_GRIPPER_DOWN,
    matrix_from_quaternion,
    quaternion_from_matrix,
    wxyz_to_xyzw,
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

#: The paper's six MetaWorld tasks.
PAPER_TASKS = (
    "hammer-v3",
    "handle-pull-v3",
    "soccer-v3",
    "box-close-v3",
    "button-press-v3",
    "window-open-v3",
)
#: The Sawyer's movable joints, named as in skil's Sawyer URDF and in MetaWorld's model.
SAWYER_JOINTS = (
    "right_j0",
    "right_j1",
    "right_j2",
    "right_j3",
    "right_j4",
    "right_j5",
    "right_j6",
    "r_close",
    "l_close",
)
#: Top-level bodies that are not task objects: the robot, its mocap target, the scenery.
ROBOT_OBJECT = "base"
NOT_TASK_OBJECTS = (ROBOT_OBJECT, "mocap", "tablelink", "RetainingWall", "world")
#: Geom groups MuJoCo draws by default (``mjvOption.geomgroup``); MetaWorld puts collision
#: meshes in group 4.
VISIBLE_GROUPS = (0, 1, 2)
#: The rotation MetaWorld's mocap holds the hand at (MuJoCo [w, x, y, z] = [1, 0, 1, 0]).
HAND_LEVEL = matrix_from_quaternion([0.0, 1.0, 0.0, 1.0])
#: Maps the hand body's frame to skil's TCP frame (GRIPPER_DOWN when the hand is level).
HAND_TO_TCP = HAND_LEVEL.T @ SAWYER_GRIPPER_DOWN
N_TASKS = 50


def supported_tasks() -> list[str]:
    """MetaWorld v3 tasks that have a scripted policy (all of them, in metaworld 3.x)."""
    return sorted(
        set(metaworld.ML1.ENV_NAMES) & set(metaworld.policies.ENV_POLICY_MAP), key=str.lower
    )


def segment_labels(model: mujoco.MjModel) -> tuple[list[tuple[str, str]], np.ndarray, list[int]]:
    """Label every body with visible geoms.

    Returns the (object, part) labels of ids 1.., the label id of each geom (0 for geoms in
    hidden groups) and the body of each label.
    """
    labels: list[tuple[str, str]] = []
    bodies: list[int] = []
    body_label: dict[int, int] = {}
    geom_label = np.zeros(model.ngeom + 1, dtype=np.uint16)  # the extra entry: "no geom"
    for g in range(model.ngeom):
        if model.geom_group[g] not in VISIBLE_GROUPS:
            continue
        body = int(model.geom_bodyid[g])
        if body not in body_label:
            labels.append(label_of_body(model, body))
            bodies.append(body)
            body_label[body] = len(labels)
        geom_label[g] = body_label[body]
    return labels, geom_label, bodies


def label_of_body(model: mujoco.MjModel, body: int) -> tuple[str, str]:
    """(object, part): the body's top-level ancestor under the world body, and its own name."""
    if body == 0:
        return ("world", "world")
    top = body
    while model.body_parentid[top] != 0:
        top = int(model.body_parentid[top])
    return (model.body(top).name, model.body(body).name)


def task_objects(model: mujoco.MjModel) -> list[str]:
    """Top-level bodies with visible geoms that are neither the robot nor the scenery."""
    labels, _, _ = segment_labels(model)
    seen: list[str] = []
    for obj, _part in labels:
        if obj not in NOT_TASK_OBJECTS and obj not in seen:
            seen.append(obj)
    return seen


class MujocoCamera:
    """Offscreen RGB, depth and geom-segmentation renders of one fixed camera of a model.

    The OpenGL context is created on the first ``render`` in the calling thread and must be
    used from that thread only (EGL/OSMesa contexts are current in one thread).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        camera: str,
        width: int,
        height: int,
        *,
        upright: bool = True,
        shadow_size: int = 1024,
    ):
        self.model = model
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"no camera {camera!r} in the model; it has {names}")
        if np.any(model.cam_sensorsize[self.camera_id] > 0):
            raise ValueError(f"camera {camera!r} uses sensor intrinsics; only fovy is supported")
        self.name = camera
        self.width = width
        self.height = height
        self.shadow_size = shadow_size
        mujoco.mj_forward(model, data)
        rotation = data.cam_xmat[self.camera_id].reshape(3, 3) @ MUJOCO_TO_OPENCV
        # Image "down" (OpenCV y) pointing up in the world: the camera hangs upside down.
        self.flipped = bool(upright and rotation[2, 1] > 0.0)
        if self.flipped:
            rotation = rotation @ np.diag([-1.0, -1.0, 1.0])
        self.position = data.cam_xpos[self.camera_id].copy()
        self.rotation = rotation
        fovy = np.deg2rad(model.cam_fovy[self.camera_id])
        f = (height / 2.0) / np.tan(fovy / 2.0)
        self.intrinsics = (f, f, (width - 1) / 2.0, (height - 1) / 2.0)
        self._gl: Any = None
        self._thread: int | None = None

    def spec(self) -> CameraSpec:
        """The camera's description (float32 depth, with segmentation)."""
        return CameraSpec(
            name=self.name,
            width=self.width,
            height=self.height,
            intrinsics=self.intrinsics,
            camera_to_base=(self.position.tolist(), quaternion_from_matrix(self.rotation).tolist()),
            segmentation=True,
        )

    def _open(self) -> None:
        from mujoco import gl_context

        if gl_context.GLContext is None:
            raise RuntimeError(f"MUJOCO_GL={GL_BACKEND}: MuJoCo has no OpenGL backend")
        m = self.model
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, self.height)
        # 4096² shadow maps cost most of the render time of small images in software GL.
        if self.shadow_size > 0:
            m.vis.quality.shadowsize = self.shadow_size
        self._gl = gl_context.GLContext(self.width, self.height)
        self._gl.make_current()
        self._context = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZERONEAR
        self._scene = mujoco.MjvScene(m, maxgeom=10000)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.shadow_size > 0)
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # site markers are not scene geometry
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._ids = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._depth = np.empty((self.height, self.width), dtype=np.float32)
        self._thread = threading.get_ident()
        # Free the context before the interpreter tears down the GL modules it needs.
        atexit.register(self.close)

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rgb (H, W, 3) uint8, depth (H, W) float32 metres, geom id (H, W) int32, −1: none)."""
        if self._gl is None:
            self._open()
        elif threading.get_ident() != self._thread:
            raise RuntimeError("MujocoCamera.render called from another thread than the first")
        self._gl.make_current()
        scene, context = self._scene, self._context
        mujoco.mjv_updateScene(
            self.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, scene
        )
        mujoco.mjr_render(self._rect, scene, context)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, context)
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            mujoco.mjr_render(self._rect, scene, context)
            mujoco.mjr_readPixels(self._ids, self._depth, self._rect, context)
        finally:
            scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
            scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0

        # Scene geom k is drawn in colour k + 1 (24 bits, little end in red); 0 is nothing.
        ids = self._ids.astype(np.int32)
        segid = ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)
        geom_of_segid = np.full(scene.ngeom + 1, -1, dtype=np.int32)
        for k in range(scene.ngeom):
            g = scene.geoms[k]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.segid >= 0:
                geom_of_segid[g.segid + 1] = g.objid
        geoms = geom_of_segid[np.clip(segid, 0, scene.ngeom)]

        extent = self.model.stat.extent
        near = self.model.vis.map.znear * extent
        far = self.model.vis.map.zfar * extent
        d = self._depth.astype(np.float64)
        depth = near / (1.0 - d * (1.0 - near / far))
        depth = np.where(d < 1.0, depth, 0.0).astype(np.float32)  # d = 1: the far plane

        # OpenGL's rows run bottom-up; an upside-down camera's image is turned by 180°.
        rgb, depth, geoms = (a[::-1] for a in (self._rgb, depth, geoms))
        if self.flipped:
            rgb, depth, geoms = (a[::-1, ::-1] for a in (rgb, depth, geoms))
        return np.ascontiguousarray(rgb), np.ascontiguousarray(depth), np.ascontiguousarray(geoms)

    def close(self) -> None:
        """Free the OpenGL context (from the thread that rendered)."""
        if self._gl is not None:
            self._context.free()
            self._gl.free()
            self._gl = None


def _half_extent_along(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, u: np.ndarray
) -> float:
    """Half the extent of a box geom along the world direction ``u``."""
    axes = data.geom_xmat[geom].reshape(3, 3)
    return float(np.sum(np.abs(axes.T @ u) * model.geom_size[geom]))


class MetaWorldServer(EnvServer):
    """EnvService around one MetaWorld v3 task (see the module docstring for the details)."""

    def __init__(
        self,
        task: str,
        camera: str = "corner",
        size: int = 128,
        *,
        upright: bool = True,
        benchmark_seed: int = 0,
        shadow_size: int = 1024,
        check_observations: str = "reset",
    ):
        if task not in metaworld.ML1.ENV_NAMES:
            raise ValueError(f"{task!r} is not a MetaWorld v3 task; one of {supported_tasks()}")
        if task not in metaworld.policies.ENV_POLICY_MAP:
            raise ValueError(f"{task!r} has no scripted policy in metaworld.policies")
        self.benchmark = metaworld.ML1(task, seed=benchmark_seed)
        env = self.benchmark.train_classes[task]()
        env.set_task(self.benchmark.train_tasks[0])
        env.reset()
        self.policy = metaworld.policies.ENV_POLICY_MAP[task]()
        model, data = env.model, env.data
        self.model, self.data = model, data
        self.camera = MujocoCamera(
            model, data, camera, size, size, upright=upright, shadow_size=shadow_size
        )
        labels, self._geom_label, self._label_bodies = segment_labels(model)
        objects = task_objects(model)
        self._object_bodies = {name: model.body(name).id for name in objects}
        self._joint_qpos = [int(model.joint(j).qposadr[0]) for j in SAWYER_JOINTS]
        self._joint_dof = [int(model.joint(j).dofadr[0]) for j in SAWYER_JOINTS]
        self._hand = model.body("hand").id
        self._pads = (model.geom("rightpad_geom").id, model.geom("leftpad_geom").id)
        versions = ", ".join(
            f"{name} {importlib.metadata.version(name)}" for name in ("metaworld", "mujoco")
        )
        spec = EnvSpec(
            task=task,
            server=f"{versions}, skil_bridge {__version__} (MUJOCO_GL={GL_BACKEND})",
            control_hz=1.0 / env.dt,
            max_steps=env.max_path_length,
            cameras=[self.camera.spec()],
            action_low=[-1.0] * 4,
            action_high=[1.0] * 4,
            action_names=["dx", "dy", "dz", "grip"],
            joint_names=SAWYER_JOINTS,
            state_names=["hand_x", "hand_y", "hand_z", "gripper_distance"],
            segment_labels=labels,
            train_instances=len(self.benchmark.train_tasks),
            test_instances=len(self.benchmark.test_tasks),
            has_expert=True,
            object_names=objects,
        )
        super().__init__(spec, env, check_observations=check_observations)
        self.instance = 0

    def reset(self, seed: int, split: int, instance: int | None, situation: int) -> None:
        """Set the split's task ``instance`` (or one drawn from ``seed``) and reset."""
        if situation != 0:
            raise InvalidArgument(
                f"ResetRequest.situation = {situation}: the MetaWorld server cannot add "
                "distractors or change the background (only situation 0)"
            )
        tasks = self.benchmark.test_tasks if split == SPLIT_TEST else self.benchmark.train_tasks
        if instance is None:
            instance = int(np.random.default_rng(seed).integers(len(tasks)))
        self.instance = instance % len(tasks)
        self.env.set_task(tasks[self.instance])
        self.env.seed(seed % 2**32)  # MetaWorld's seeding takes 32-bit seeds
        self.last_obs, self.last_info = self.env.reset()

    def step(self, action: np.ndarray, joint_targets: np.ndarray) -> StepOutcome:
        """Step MetaWorld; instability ends the episode."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.last_obs, self.last_info = obs, info
        message = ""
        if self.env._did_see_sim_exception:
            terminated = True
            message = "MuJoCo became unstable (a simulation warning); the episode ends"
        return StepOutcome(
            reward=float(reward),
            success=bool(info.get("success", 0.0)),
            terminated=bool(terminated),
            truncated=bool(truncated),
            message=message,
        )

    def _pose(self, body: int) -> tuple[list[float], list[float]]:
        return (
            self.data.xpos[body].tolist(),
            wxyz_to_xyzw(self.data.xquat[body]).tolist(),
        )

    def observe(self) -> Frame:
        """Render the camera and read the robot's and the objects' state."""
        data = self.data
        rgb, depth, geoms = self.camera.render(data)
        segmentation = self._geom_label[geoms]  # geom −1 indexes the trailing "no geom" 0
        poses = {k + 1: self._pose(body) for k, body in enumerate(self._label_bodies)}
        hand_rotation = data.xmat[self._hand].reshape(3, 3) @ HAND_TO_TCP
        tcp = (data.xpos[self._hand].tolist(), quaternion_from_matrix(hand_rotation).tolist())
        right, left = self._pads
        gap = data.geom_xpos[left] - data.geom_xpos[right]
        distance = float(np.linalg.norm(gap))
        u = gap / distance if distance > 0 else np.array([0.0, 1.0, 0.0])
        width = distance - _half_extent_along(self.model, data, right, u)
        width -= _half_extent_along(self.model, data, left, u)
        return Frame(
            cameras=[CameraFrame(rgb, depth, segmentation, segment_poses=poses)],
            joint_positions=data.qpos[self._joint_qpos].tolist(),
            joint_velocities=data.qvel[self._joint_dof].tolist(),
            tcp_pose=tcp,
            gripper_width=max(width, 0.0),
            state=np.asarray(self.last_obs[:4], dtype=np.float64).tolist(),
            objects={name: self._pose(body) for name, body in self._object_bodies.items()},
        )

    def expert_action(self) -> np.ndarray:
        """MetaWorld's scripted policy on the latest observation, clipped to [-1, 1].

        ML1 tasks hide the goal (obs[-3:] is zero); the policies of e.g. box-close, soccer and
        hammer steer by it, so the expert reads the observation with the goal filled in.
        """
        obs = np.array(self.last_obs, dtype=np.float64)
        obs[-3:] = self.env._get_pos_goal()
        action = self.policy.get_action(obs)
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)

    def close(self) -> None:
        """Free the renderer and the env."""
        self.camera.close()
        self.env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m skil_bridge.metaworld --task TASK --port N``."""
    parser = argparse.ArgumentParser(
        prog="python -m skil_bridge.metaworld",
        description="Serve a MetaWorld v3 task over EnvService (RGB, metric depth, per-body "
        "segmentation, the scripted expert). Train/test instances: ML1's 50 train / 50 test "
        "tasks.",
    )
    parser.add_argument("--task", default="button-press-v3", help="e.g. %(default)s")
    parser.add_argument("--camera", default="corner", help="a camera of the model (%(default)s)")
    parser.add_argument("--size", type=int, default=128, help="image width and height, pixels")
    parser.add_argument(
        "--no-upright",
        dest="upright",
        action="store_false",
        help="keep upside-down cameras (MetaWorld's 'corner') as mounted",
    )
    parser.add_argument(
        "--benchmark-seed", type=int, default=0, help="seed of metaworld.ML1's task draws"
    )
    parser.add_argument(
        "--shadow-size",
        type=int,
        default=1024,
        help="shadow map size, pixels (MetaWorld's model: 4096; 0: no shadows, the fastest "
        "render in software OpenGL). Default: %(default)s",
    )

    def build(args: argparse.Namespace) -> EnvServer:
        if args.size < 1:
            parser.error(f"--size {args.size}: must be ≥ 1")
        try:
            return MetaWorldServer(
                args.task,
                args.camera,
                args.size,
                upright=args.upright,
                benchmark_seed=args.benchmark_seed,
                shadow_size=args.shadow_size,
            )
        except ValueError as error:
            parser.error(str(error))

    return cli(build, parser, argv)


if __name__ == "__main__":
    sys.exit(main())
