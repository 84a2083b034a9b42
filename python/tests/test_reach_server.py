"""The reach env served over a real gRPC channel on localhost."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from collections.abc import Iterator

import grpc
import numpy as np
import pytest
from conftest import PYTHON_DIR, ServerProcess, content

from skil_bridge.envs import reach
from skil_bridge.geometry import matrix_from_quaternion, pose_matrix
from skil_bridge.images import depth_metres, image_array
from skil_bridge.proto import GRPC_OPTIONS, PROTOCOL, env_pb2, env_pb2_grpc, types_pb2
from skil_bridge.server import EnvServer, serve
from skil_bridge.validation import check_description, check_observation


@pytest.fixture(scope="module")
def stub() -> Iterator[env_pb2_grpc.EnvServiceStub]:
    """An in-process reach server and a stub on a real localhost channel."""
    with serve(reach.ReachServer(), 0) as handle:
        channel = grpc.insecure_channel(handle.address, options=list(GRPC_OPTIONS))
        yield env_pb2_grpc.EnvServiceStub(channel)
        channel.close()


def reset(stub, seed: int = 0, **kw) -> env_pb2.StepReply:
    return stub.Reset(env_pb2.ResetRequest(seed=seed, **kw), timeout=10)


def step(stub, action) -> env_pb2.StepReply:
    return stub.Step(env_pb2.StepRequest(action=list(action)), timeout=10)


def rpc_error(call, *args) -> grpc.RpcError:
    with pytest.raises(grpc.RpcError) as error:
        call(*args, timeout=10)
    return error.value


def test_describe(stub) -> None:
    d = stub.Describe(env_pb2.DescribeRequest(), timeout=10)
    check_description(d)
    assert (d.protocol, d.task, d.control_hz, d.max_steps) == (PROTOCOL, "reach", 80.0, 150)
    (cam,) = d.cameras
    assert (cam.name, cam.width, cam.height, cam.segmentation) == ("front", 64, 64, True)
    k = cam.intrinsics
    assert (k.fx, k.fy, k.cx, k.cy) == (56.0, 56.0, 31.5, 31.5)
    assert cam.depth_format == types_pb2.PIXEL_FORMAT_DEPTH_F32_METRES
    np.testing.assert_allclose(cam.camera_to_base.position, reach.CAMERA_POSITION)
    # The optical axis (camera z) points at the look-at point.
    rot = matrix_from_quaternion(cam.camera_to_base.orientation)
    to_target = np.subtract(reach.CAMERA_LOOK_AT, reach.CAMERA_POSITION)
    np.testing.assert_allclose(rot[:, 2], to_target / np.linalg.norm(to_target), atol=1e-12)
    assert rot[2, 1] < 0  # image "down" (camera y) points down in the world
    assert [(s.object, s.part) for s in d.segment_labels] == [("target", ""), ("hand", "")]
    assert list(d.robot.joint_names) == []
    assert list(d.robot.state_names) == ["hand_x", "hand_y", "hand_z", "gripper_opening"]
    a = d.action_space
    assert (a.kind, a.dim, list(a.low), list(a.high)) == (
        env_pb2.ACTION_KIND_VECTOR,
        4,
        [-1.0] * 4,
        [1.0] * 4,
    )
    assert (d.train_instances, d.test_instances, d.has_expert) == (3, 2, True)
    assert list(d.object_names) == ["target"]


def test_reset_is_deterministic_in_the_seed(stub) -> None:
    first = reset(stub, 7)
    step(stub, [1, 0, 0, 0])
    again = reset(stub, 7)
    assert content(first) == content(again)
    other = reset(stub, 8)
    assert list(other.observation.objects[0].pose.position) != list(
        first.observation.objects[0].pose.position
    )
    assert (first.reward, first.success, first.terminated, first.truncated) == (0, 0, 0, 0)
    assert first.observation.time == 0.0


def test_reset_observation_matches_the_description(stub) -> None:
    d = stub.Describe(env_pb2.DescribeRequest(), timeout=10)
    obs = reset(stub, 3).observation
    check_observation(obs, d)
    robot = obs.robot
    np.testing.assert_allclose(robot.state, [0.0, 0.6, 0.2, 1.0])
    np.testing.assert_allclose(robot.tcp_pose.position, reach.HAND_START)
    np.testing.assert_allclose(
        matrix_from_quaternion(robot.tcp_pose.orientation), reach.GRIPPER_DOWN_MATRIX, atol=1e-12
    )
    assert robot.gripper_width == pytest.approx(0.08)
    (target,) = obs.objects
    assert target.name == "target"
    (cam,) = obs.cameras
    assert cam.camera == "front"
    assert sorted(p.id for p in cam.segment_poses) == [1, 2]
    assert list(cam.segment_poses[0].pose.position) == list(target.pose.position)


def test_instances_follow_split_and_index(stub) -> None:
    def radius(reply: env_pb2.StepReply) -> float:
        return reply.observation.objects[0].pose.position[2]  # the sphere rests on the table

    assert radius(reset(stub, 1, split=types_pb2.SPLIT_TRAIN, instance=2)) == 0.04
    assert radius(reset(stub, 1, split=types_pb2.SPLIT_TEST, instance=1)) == 0.045
    assert radius(reset(stub, 1, split=types_pb2.SPLIT_TEST, instance=3)) == 0.045  # modulo 2
    drawn = {radius(reset(stub, seed, split=types_pb2.SPLIT_TEST)) for seed in range(20)}
    assert drawn == {0.025, 0.045}


def test_step_moves_the_hand_and_clips_to_the_workspace(stub) -> None:
    reset(stub, 0)
    reply = step(stub, [1.0, -0.5, 0.25, 1.0])
    np.testing.assert_allclose(reply.observation.robot.state[:3], [0.01, 0.595, 0.2025])
    assert reply.observation.robot.state[3] == pytest.approx(0.8)  # closing at 0.2 per step
    assert reply.observation.time == pytest.approx(1 / 80)
    assert reply.reward < 0 and "distance to the target" in reply.message
    for _ in range(40):
        reply = step(stub, [0, 0, -1, 0])
    assert reply.observation.robot.state[2] == pytest.approx(0.05)  # the workspace's floor


def test_depth_and_segmentation_agree_with_the_geometry(stub) -> None:
    d = stub.Describe(env_pb2.DescribeRequest(), timeout=10)
    cam_desc = d.cameras[0]
    reply = reset(stub, 5)
    for _ in range(15):  # bring the hand down to where it covers pixels over the table
        reply = step(stub, [0, 0.3, -1, 0])
    cam = reply.observation.cameras[0]
    depth = depth_metres(cam.depth)
    seg = image_array(cam.segmentation, "seg", types_pb2.PIXEL_FORMAT_LABEL_U16, 64, 64)
    rgb = image_array(cam.rgb, "rgb", types_pb2.PIXEL_FORMAT_RGB8, 64, 64)
    k = cam_desc.intrinsics
    to_base = pose_matrix(cam_desc.camera_to_base)
    v, u = np.mgrid[0:64, 0:64]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u, float)], axis=-1)
    points = rays * depth[..., None] @ to_base[:3, :3].T + to_base[:3, 3]

    poses = {p.id: np.array(p.pose.position) for p in cam.segment_poses}
    target_radius = poses[1][2]
    for seg_id, radius in ((1, target_radius), (2, reach.HAND_RADIUS)):
        mask = seg == seg_id
        assert mask.sum() >= 4, f"segment {seg_id} covers {mask.sum()} pixels"
        distance = np.linalg.norm(points[mask] - poses[seg_id], axis=1)
        np.testing.assert_allclose(distance, radius, atol=1e-5)
    table = (seg == 0) & np.isfinite(depth)
    np.testing.assert_allclose(points[table][:, 2], 0.0, atol=1e-5)
    assert np.all(np.isnan(depth[(seg == 0) & ~table]))  # background: no depth
    # The target's pixels are coloured by its instance (red for instance 0 of train).
    red = reset(stub, 5, instance=0).observation.cameras[0]
    red_rgb = image_array(red.rgb).astype(int)
    red_seg = image_array(red.segmentation)
    on = red_rgb[red_seg == 1]
    assert np.all(on[:, 0] > on[:, 1] + 30)
    assert rgb.dtype == np.uint8


@pytest.mark.parametrize(("split", "seed"), [(0, 0), (0, 11), (1, 4), (1, 23)])
def test_expert_reaches_success_within_max_steps(stub, split: int, seed: int) -> None:
    reply = reset(stub, seed, split=split)
    steps = 0
    while not reply.success and steps < 150:
        action = stub.ExpertAction(env_pb2.ExpertActionRequest(), timeout=10).action
        assert len(action) == 4 and all(-1 <= a <= 1 for a in action)
        reply = step(stub, action)
        steps += 1
    assert reply.success, f"no success after {steps} steps: {reply.message}"
    assert steps < 100


def test_episode_is_truncated_at_max_steps_and_then_refuses_steps(stub) -> None:
    reset(stub, 2)
    for n in range(1, 151):
        reply = step(stub, [0, 0, 0, 0])
        assert reply.truncated == (n == 150)
    error = rpc_error(stub.Step, env_pb2.StepRequest(action=[0, 0, 0, 0]))
    assert error.code() == grpc.StatusCode.FAILED_PRECONDITION
    assert "truncated" in error.details() and "call Reset" in error.details()
    error = rpc_error(stub.ExpertAction, env_pb2.ExpertActionRequest())
    assert error.code() == grpc.StatusCode.FAILED_PRECONDITION


@pytest.mark.parametrize(
    ("action", "details"),
    [
        ([0, 0, 0], "StepRequest.action has 3 values, the action space has 4"),
        ([0, 0, 0, 0, 0], "StepRequest.action has 5 values, the action space has 4"),
        ([0, math.nan, 0, 0], "StepRequest.action[1] is nan: every value must be finite"),
        ([0, 0, math.inf, 0], "StepRequest.action[2] is inf: every value must be finite"),
        (
            [0, 0, 0, 1.5],
            "StepRequest.action[3] = 1.5 is outside the action space's bounds [-1, 1]",
        ),
    ],
)
def test_invalid_actions_are_invalid_argument_naming_the_field(stub, action, details) -> None:
    reset(stub, 0)
    error = rpc_error(stub.Step, env_pb2.StepRequest(action=action))
    assert error.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert error.details() == details
    step(stub, [0, 0, 0, 0])  # the episode goes on


def test_joint_targets_must_match_the_joint_names(stub) -> None:
    reset(stub, 0)
    error = rpc_error(stub.Step, env_pb2.StepRequest(action=[0] * 4, joint_targets=[0.1, 0.2]))
    assert error.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert error.details() == (
        "StepRequest.joint_targets has 2 values, RobotSpace.joint_names has 0"
    )


def test_bad_reset_requests_are_invalid_argument(stub) -> None:
    reset(stub, 0)
    error = rpc_error(stub.Reset, env_pb2.ResetRequest(situation=1))
    assert error.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "ResetRequest.situation = 1" in error.details()
    error = rpc_error(stub.Reset, env_pb2.ResetRequest(split=5))
    assert error.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "ResetRequest.split = 5 is not a Split" in error.details()
    step(stub, [0, 0, 0, 0])  # the episode before the refused resets goes on


def test_step_before_reset_is_failed_precondition() -> None:
    with serve(reach.ReachServer(), 0) as handle:
        channel = grpc.insecure_channel(handle.address)
        fresh = env_pb2_grpc.EnvServiceStub(channel)
        error = rpc_error(fresh.Step, env_pb2.StepRequest(action=[0, 0, 0, 0]))
        assert error.code() == grpc.StatusCode.FAILED_PRECONDITION
        assert error.details() == "Step without an episode: call Reset first"
        error = rpc_error(fresh.ExpertAction, env_pb2.ExpertActionRequest())
        assert error.code() == grpc.StatusCode.FAILED_PRECONDITION
        channel.close()


def test_cli_prints_the_ready_line_and_exits_cleanly_on_sigterm(
    reach_process: ServerProcess,
) -> None:
    assert reach_process.task == "reach"
    assert reach_process.address.startswith("127.0.0.1:")
    stub = reach_process.stub()
    assert stub.Describe(env_pb2.DescribeRequest(), timeout=10).task == "reach"
    assert reach_process.stop(signal.SIGTERM) == 0


def test_cli_exits_cleanly_on_sigint(reach_process: ServerProcess) -> None:
    reset(reach_process.stub(), 0)
    assert reach_process.stop(signal.SIGINT) == 0


def test_cli_hand_start_option() -> None:
    from conftest import start_server

    server = start_server(["-m", "skil_bridge.envs.reach", "--hand-start", "0.1,0.7,0.3"])
    try:
        state = reset(server.stub(), 0).observation.robot.state
        np.testing.assert_allclose(state[:3], [0.1, 0.7, 0.3])
    finally:
        assert server.stop() == 0
    bad = subprocess.run(
        [sys.executable, "-m", "skil_bridge.envs.reach", "--port", "0", "--hand-start", "1,0,0"],
        cwd=PYTHON_DIR,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "is not in the workspace" in bad.stderr


def test_cli_help_documents_the_fault_flags() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "skil_bridge.envs.reach", "--help"],
        cwd=PYTHON_DIR,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    for flag in ("--die-at-step", "--hang-at-step", "--bad-observation-at-step", "--bad-kind"):
        assert flag in out
    assert "nan-state" in out and "wrong-image-size" in out and "--hand-start" in out


class _NanAfterReset(reach.ReachServer):
    """A reach server whose observations after the first of an episode carry a NaN state."""

    def observe(self):
        frame = super().observe()
        if self.steps > 0:
            frame.state = [math.nan, *frame.state[1:]]
        return frame


@pytest.mark.parametrize(("mode", "checked"), [("all", True), ("reset", False), ("none", False)])
def test_check_observations_chooses_what_the_server_checks(mode: str, checked: bool) -> None:
    server = _NanAfterReset()
    server.check_observations = mode
    with serve(server, 0) as handle:
        channel = grpc.insecure_channel(handle.address, options=list(GRPC_OPTIONS))
        s = env_pb2_grpc.EnvServiceStub(channel)
        check_observation(reset(s).observation, s.Describe(env_pb2.DescribeRequest(), timeout=10))
        if checked:
            error = rpc_error(s.Step, env_pb2.StepRequest(action=[0, 0, 0, 0]))
            assert error.code() == grpc.StatusCode.INTERNAL
            assert "Observation.robot.state" in error.details()
        else:
            # Sent as it is: the client's own check on arrival names the field.
            assert math.isnan(step(s, [0, 0, 0, 0]).observation.robot.state[0])
        channel.close()


def test_a_bad_first_observation_is_refused_by_default() -> None:
    class NanAlways(reach.ReachServer):
        def observe(self):
            frame = super().observe()
            frame.state = [math.nan, *frame.state[1:]]
            return frame

    with serve(NanAlways(), 0) as handle:
        channel = grpc.insecure_channel(handle.address, options=list(GRPC_OPTIONS))
        error = rpc_error(env_pb2_grpc.EnvServiceStub(channel).Reset, env_pb2.ResetRequest())
        assert error.code() == grpc.StatusCode.INTERNAL
        assert "Observation.robot.state" in error.details()
        channel.close()


def test_an_unknown_check_mode_is_refused() -> None:
    class Bare(EnvServer):
        def observe(self):
            raise NotImplementedError

    with pytest.raises(ValueError, match="check_observations = 'some': one of all, reset, none"):
        Bare(reach.reach_spec(), check_observations="some")
