"""Poses and rotations as the protocol writes them: position [x, y, z], quaternion [qx, qy, qz, qw].

A *pose-like* value is either a ``(position, quaternion)`` pair or a 4×4 homogeneous transform.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Union

import numpy as np
import numpy.typing as npt

from skil_bridge.proto import types_pb2

#: ``(position [x, y, z], quaternion [qx, qy, qz, qw])`` or a 4×4 homogeneous transform.
PoseLike = Union[tuple[Sequence[float], Sequence[float]], npt.ArrayLike]  # noqa: UP007 (3.10 alias)

#: Rotation from MuJoCo's camera axes (x right, y up, looking along −z) to OpenCV's (x right,
#: y down, z forward): ``R_opencv = R_mujoco @ MUJOCO_TO_OPENCV``.
MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])

IDENTITY_QUATERNION = (0.0, 0.0, 0.0, 1.0)

#: skil's Sawyer TCP orientation with the gripper pointing down (``hand_rotation`` of the
#: sawyer-sim robot): TCP z = base −z, TCP x = base −y, TCP y = base −x.
SAWYER_GRIPPER_DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def quaternion_from_matrix(rotation: npt.ArrayLike) -> np.ndarray:
    """Unit quaternion [qx, qy, qz, qw] of a 3×3 rotation matrix, with qw ≥ 0."""
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f"a rotation matrix is 3×3, got shape {m.shape}")
    # Shepperd's method: branch on the largest diagonal term for numerical stability.
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    out /= np.linalg.norm(out)
    return -out if out[3] < 0.0 else out


def matrix_from_quaternion(quaternion: Sequence[float]) -> np.ndarray:
    """3×3 rotation matrix of a quaternion [qx, qy, qz, qw] (normalised first)."""
    x, y, z, w = np.asarray(quaternion, dtype=np.float64) / np.linalg.norm(quaternion)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def wxyz_to_xyzw(quaternion: Sequence[float]) -> np.ndarray:
    """MuJoCo's quaternion order [w, x, y, z] to the protocol's [x, y, z, w]."""
    w, x, y, z = quaternion
    return np.array([x, y, z, w], dtype=np.float64)


def look_at(
    position: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """Rotation (camera to world, OpenCV axes) of a camera at ``position`` looking at ``target``.

    The camera's z axis points at the target, x to the right of the image and y down, with the
    world's ``up`` direction towards the top of the image.
    """
    forward = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    norm = np.linalg.norm(right)
    if norm < 1e-9:
        raise ValueError("look_at: the viewing direction is parallel to `up`")
    right /= norm
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def _pose_floats(pose: PoseLike, field: str) -> tuple[list[float], list[float]]:
    """``pose_parts`` as plain lists.

    The checks run on Python floats: for seven numbers that is several times faster than numpy's
    per-call overhead, and an observation carries dozens of poses.
    """
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        position = np.asarray(pose[0], dtype=np.float64).reshape(-1).tolist()
        quaternion = np.asarray(pose[1], dtype=np.float64).reshape(-1).tolist()
    else:
        matrix = np.asarray(pose, dtype=np.float64)
        if matrix.shape != (4, 4):
            raise ValueError(
                f"{field}: expected (position, quaternion) or a 4×4 matrix, got shape "
                f"{matrix.shape}"
            )
        position = matrix[:3, 3].tolist()
        quaternion = quaternion_from_matrix(matrix[:3, :3]).tolist()
    if len(position) != 3:
        raise ValueError(f"{field}.position has {len(position)} values, a position has 3")
    if len(quaternion) != 4:
        raise ValueError(
            f"{field}.orientation has {len(quaternion)} values, a quaternion [qx, qy, qz, qw] has 4"
        )
    if not all(math.isfinite(v) for v in (*position, *quaternion)):
        raise ValueError(f"{field}: non-finite value in {position}, {quaternion}")
    norm = math.sqrt(sum(v * v for v in quaternion))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"{field}.orientation has norm {norm:.6f}, a rotation quaternion has 1")
    return position, [v / norm for v in quaternion]


def pose_parts(pose: PoseLike, field: str) -> tuple[np.ndarray, np.ndarray]:
    """Split a pose-like value into (position (3,), unit quaternion (4,)), checked.

    Raises ValueError naming ``field`` when a length is wrong, a value is not finite or the
    quaternion is far from unit length.
    """
    position, quaternion = _pose_floats(pose, field)
    return np.array(position), np.array(quaternion)


def pose_message(pose: PoseLike, field: str = "pose") -> types_pb2.Pose:
    """A ``skil.v1.Pose`` from a pose-like value (see ``pose_parts`` for the checks)."""
    position, quaternion = _pose_floats(pose, field)
    return types_pb2.Pose(position=position, orientation=quaternion)


def pose_lists(
    poses: Sequence[PoseLike], field_of: Callable[[int], str]
) -> list[tuple[list[float], list[float]]]:
    """Many poses as checked ``(position, unit quaternion)`` float lists, in one vectorised pass.

    ``field_of(i)`` names the i-th pose in errors. Poses that are not all ``(position,
    quaternion)`` pairs of the right lengths, or that fail a check, go through the one-pose
    checks of ``pose_message`` one by one, so the results and the errors are the same as its own.
    """
    if poses and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in poses):
        try:
            positions = np.array([p[0] for p in poses], dtype=np.float64)
            quaternions = np.array([p[1] for p in poses], dtype=np.float64)
        except ValueError:  # ragged: one of them is malformed
            positions = quaternions = None
        n = len(poses)
        if (
            positions is not None
            and quaternions is not None
            and positions.shape == (n, 3)
            and quaternions.shape == (n, 4)
        ):
            norms = np.linalg.norm(quaternions, axis=1)
            good = np.isfinite(positions).all(axis=1) & np.isfinite(norms)
            if good.all() and bool((np.abs(norms - 1.0) <= 1e-3).all()):
                quaternions /= norms[:, None]
                return list(zip(positions.tolist(), quaternions.tolist(), strict=True))
    return [_pose_floats(p, field_of(i)) for i, p in enumerate(poses)]


def pose_messages(
    poses: Sequence[PoseLike], field_of: Callable[[int], str]
) -> list[types_pb2.Pose]:
    """``pose_message`` of many poses, checked in one vectorised pass (see ``pose_lists``)."""
    return [types_pb2.Pose(position=p, orientation=q) for p, q in pose_lists(poses, field_of)]


def pose_matrix(pose: types_pb2.Pose, field: str = "pose") -> np.ndarray:
    """The 4×4 homogeneous transform of a ``skil.v1.Pose``, checked like ``pose_parts``."""
    position, quaternion = pose_parts((list(pose.position), list(pose.orientation)), field)
    out = np.eye(4)
    out[:3, :3] = matrix_from_quaternion(quaternion)
    out[:3, 3] = position
    return out
