"""Pose messages: the vectorised ``pose_messages`` against ``pose_message`` one by one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skil_bridge.geometry import pose_message, pose_messages


def random_poses(n: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    # Within the 1e-3 norm tolerance, not exactly unit: both paths must normalise the same way.
    q /= np.linalg.norm(q, axis=1, keepdims=True) / (1 + rng.uniform(-5e-4, 5e-4, size=(n, 1)))
    return [(p.tolist(), r.tolist()) for p, r in zip(rng.normal(size=(n, 3)), q, strict=True)]


def field(i: int) -> str:
    return f"poses[{i}]"


def test_many_poses_are_the_messages_of_each() -> None:
    poses = random_poses(30)
    batch = pose_messages(poses, field)
    one_by_one = [pose_message(p, field(i)) for i, p in enumerate(poses)]
    assert batch == one_by_one
    q = batch[3].orientation
    assert math.isclose(sum(v * v for v in q), 1.0, rel_tol=1e-12)


def test_matrices_and_arrays_are_accepted_like_pose_message() -> None:
    m = np.eye(4)
    m[:3, 3] = [0.1, 0.2, 0.3]
    poses = [m, (np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 0.0, 1.0]))]
    assert pose_messages(poses, field) == [pose_message(p, field(i)) for i, p in enumerate(poses)]
    assert pose_messages([], field) == []


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (([0.0, 0.0], [0.0, 0.0, 0.0, 1.0]), r"poses\[2\]\.position has 2 values"),
        (([0.0, 0.0, math.nan], [0.0, 0.0, 0.0, 1.0]), r"poses\[2\]: non-finite value"),
        (([0.0, 0.0, 0.0], [0.0, 0.0, math.inf, 1.0]), r"poses\[2\]: non-finite value"),
        (([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0]), r"poses\[2\]\.orientation has norm 2\.0"),
        (([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), r"poses\[2\]\.orientation has 3 values"),
    ],
)
def test_a_bad_pose_is_named_as_pose_message_names_it(bad, message: str) -> None:
    poses = random_poses(4)
    poses[2] = bad
    with pytest.raises(ValueError, match=message):
        pose_messages(poses, field)
