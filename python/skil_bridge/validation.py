"""Checks of protocol messages against an ``EnvDescription``; each error names the field.

The server runs ``check_action`` on every ``StepRequest`` and ``check_observation`` on the
observations its env produces (``EnvServer.check_observations``: by default the first of each
episode); a client can run the latter on what it receives.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skil_bridge.geometry import pose_parts
from skil_bridge.images import DEPTH_F32, DEPTH_U16, LABEL_U16, RGB8, ImageError, image_array
from skil_bridge.proto import env_pb2, types_pb2


class ProtocolError(ValueError):
    """A message breaks the protocol or disagrees with the description; the text names the field."""


def _finite(values: np.ndarray, field: str) -> None:
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise ProtocolError(f"{field}[{i}] is {values[i]}: every value must be finite")


def check_action(values: Sequence[float], space: env_pb2.ActionSpace, field: str) -> np.ndarray:
    """The action as a float32 array, after checking its length, finiteness and bounds."""
    action = np.asarray(values, dtype=np.float32)
    if action.shape != (space.dim,):
        raise ProtocolError(f"{field} has {action.size} values, the action space has {space.dim}")
    _finite(action, field)
    # Compare in float32: the bounds are doubles, the action floats, and f32(0.1) > 0.1.
    low = np.asarray(space.low, dtype=np.float32)
    high = np.asarray(space.high, dtype=np.float32)
    outside = np.flatnonzero((action < low) | (action > high))
    if outside.size:
        i = int(outside[0])
        raise ProtocolError(
            f"{field}[{i}] = {float(action[i]):g} is outside the action space's bounds "
            f"[{space.low[i]:g}, {space.high[i]:g}]"
        )
    return action


def check_joint_targets(values: Sequence[float], joint_names: Sequence[str], field: str) -> None:
    """Joint targets are either absent or one finite value per described joint."""
    if not len(values):
        return
    if len(values) != len(joint_names):
        raise ProtocolError(
            f"{field} has {len(values)} values, RobotSpace.joint_names has {len(joint_names)}"
        )
    _finite(np.asarray(values, dtype=np.float64), field)


def _check_pose(pose: types_pb2.Pose, field: str) -> None:
    try:
        pose_parts((list(pose.position), list(pose.orientation)), field)
    except ValueError as error:
        raise ProtocolError(str(error)) from None


def _check_camera(
    cam: types_pb2.CameraObservation,
    desc: env_pb2.CameraDescription,
    labels: int,
    field: str,
) -> None:
    if cam.camera != desc.name:
        raise ProtocolError(
            f"{field}.camera is {cam.camera!r}, the described camera is {desc.name!r}"
        )
    size = {"width": desc.width, "height": desc.height}
    try:
        if not cam.HasField("rgb"):
            raise ProtocolError(f"{field}.rgb is missing")
        image_array(cam.rgb, f"{field}.rgb", RGB8, **size)
        if not cam.HasField("depth"):
            raise ProtocolError(f"{field}.depth is missing")
        image_array(cam.depth, f"{field}.depth", desc.depth_format, **size)
        if desc.segmentation:
            if not cam.HasField("segmentation"):
                raise ProtocolError(
                    f"{field}.segmentation is missing; camera {desc.name!r} is described with one"
                )
            ids = image_array(cam.segmentation, f"{field}.segmentation", LABEL_U16, **size)
            top = int(ids.max())
            if top > labels:
                raise ProtocolError(
                    f"{field}.segmentation has segment id {top}, EnvDescription.segment_labels "
                    f"has {labels} entries"
                )
        elif cam.HasField("segmentation"):
            raise ProtocolError(
                f"{field}.segmentation is set; camera {desc.name!r} is described without one"
            )
    except ImageError as error:
        raise ProtocolError(str(error)) from None
    for j, sp in enumerate(cam.segment_poses):
        if not 1 <= sp.id <= labels:
            raise ProtocolError(
                f"{field}.segment_poses[{j}].id is {sp.id}, EnvDescription.segment_labels has "
                f"{labels} entries"
            )
        _check_pose(sp.pose, f"{field}.segment_poses[{j}].pose")


def check_observation(
    obs: types_pb2.Observation, desc: env_pb2.EnvDescription, field: str = "Observation"
) -> None:
    """Check an observation against the description.

    Checks the cameras, image sizes and formats, segment ids, lengths of the robot's vectors,
    finiteness and object names.
    """
    if len(obs.cameras) != len(desc.cameras):
        raise ProtocolError(
            f"{field}.cameras has {len(obs.cameras)} entries, EnvDescription.cameras has "
            f"{len(desc.cameras)}"
        )
    for i, (cam, cam_desc) in enumerate(zip(obs.cameras, desc.cameras, strict=True)):
        _check_camera(cam, cam_desc, len(desc.segment_labels), f"{field}.cameras[{i}]")
    robot = obs.robot
    joints = len(desc.robot.joint_names)
    if len(robot.joint_positions) != joints:
        raise ProtocolError(
            f"{field}.robot.joint_positions has {len(robot.joint_positions)} values, "
            f"RobotSpace.joint_names has {joints}"
        )
    if robot.joint_velocities and len(robot.joint_velocities) != joints:
        raise ProtocolError(
            f"{field}.robot.joint_velocities has {len(robot.joint_velocities)} values, "
            f"RobotSpace.joint_names has {joints}"
        )
    states = len(desc.robot.state_names)
    if states and len(robot.state) != states:
        raise ProtocolError(
            f"{field}.robot.state has {len(robot.state)} values, RobotSpace.state_names has "
            f"{states}"
        )
    for name in ("joint_positions", "joint_velocities", "state"):
        _finite(np.asarray(getattr(robot, name), dtype=np.float64), f"{field}.robot.{name}")
    if robot.HasField("tcp_pose"):
        _check_pose(robot.tcp_pose, f"{field}.robot.tcp_pose")
    if robot.HasField("gripper_width") and not np.isfinite(robot.gripper_width):
        raise ProtocolError(f"{field}.robot.gripper_width is {robot.gripper_width}")
    known = set(desc.object_names)
    for i, obj in enumerate(obs.objects):
        if obj.name not in known:
            raise ProtocolError(
                f"{field}.objects[{i}].name is {obj.name!r}, not one of "
                f"EnvDescription.object_names {sorted(known)}"
            )
        _check_pose(obj.pose, f"{field}.objects[{i}].pose")
    if not np.isfinite(obs.time) or obs.time < 0:
        raise ProtocolError(f"{field}.time is {obs.time}")


def check_description(desc: env_pb2.EnvDescription) -> None:
    """Check that a description is self-consistent (what a client relies on)."""
    if desc.protocol != "skil.v1":
        raise ProtocolError(f"EnvDescription.protocol is {desc.protocol!r}, expected 'skil.v1'")
    if not desc.cameras:
        raise ProtocolError("EnvDescription.cameras is empty: an env has at least one camera")
    if not (np.isfinite(desc.control_hz) and desc.control_hz > 0):
        raise ProtocolError(f"EnvDescription.control_hz is {desc.control_hz}, must be > 0")
    names = [c.name for c in desc.cameras]
    for i, cam in enumerate(desc.cameras):
        field = f"EnvDescription.cameras[{i}]"
        if not cam.name or names.count(cam.name) > 1:
            raise ProtocolError(f"{field}.name {cam.name!r} is empty or not unique")
        if cam.width == 0 or cam.height == 0:
            raise ProtocolError(f"{field} is {cam.width}×{cam.height}")
        k = cam.intrinsics
        if not all(np.isfinite([k.fx, k.fy, k.cx, k.cy])) or k.fx <= 0 or k.fy <= 0:
            raise ProtocolError(f"{field}.intrinsics fx={k.fx} fy={k.fy} must be finite and > 0")
        if not cam.HasField("camera_to_base"):
            raise ProtocolError(f"{field}.camera_to_base is missing")
        _check_pose(cam.camera_to_base, f"{field}.camera_to_base")
        if cam.depth_format not in (DEPTH_F32, DEPTH_U16):
            raise ProtocolError(f"{field}.depth_format is not a depth format")
    space = desc.action_space
    if space.dim == 0:
        raise ProtocolError("EnvDescription.action_space.dim is 0")
    for name in ("low", "high"):
        values = getattr(space, name)
        if len(values) != space.dim:
            raise ProtocolError(
                f"EnvDescription.action_space.{name} has {len(values)} values, dim is {space.dim}"
            )
    if any(lo > hi for lo, hi in zip(space.low, space.high, strict=True)):
        raise ProtocolError("EnvDescription.action_space: a low bound exceeds its high bound")
    if space.names and len(space.names) != space.dim:
        raise ProtocolError(
            f"EnvDescription.action_space.names has {len(space.names)} entries, dim is {space.dim}"
        )
    if space.kind == env_pb2.ACTION_KIND_JOINT_POSITIONS and space.dim != len(
        desc.robot.joint_names
    ):
        raise ProtocolError(
            f"EnvDescription.action_space.dim is {space.dim}, joint-position actions need one "
            f"per RobotSpace.joint_names ({len(desc.robot.joint_names)})"
        )
