"""PolicyClient's marshalling, against a small in-process PolicyService servicer."""

from __future__ import annotations

from collections.abc import Iterator
from concurrent import futures

import grpc
import numpy as np
import pytest

from skil_bridge import ActInput, PolicyClient, PolicyError
from skil_bridge.geometry import matrix_from_quaternion, pose_matrix
from skil_bridge.images import depth_metres, image_array
from skil_bridge.proto import GRPC_OPTIONS, PROTOCOL, policy_pb2, policy_pb2_grpc

STATE_DIM, ACTION_DIM, STEPS, K = 8, 4, 3, 5


def description(reads_descriptors: bool = True) -> policy_pb2.PolicyDescription:
    return policy_pb2.PolicyDescription(
        protocol=PROTOCOL,
        policy="fake",
        task="reach",
        obs_horizon=2,
        action_horizon=2,
        action_dim=ACTION_DIM,
        state_dim=STATE_DIM,
        reads_descriptors=reads_descriptors,
        keypoints=K,
        image_width=6,
        image_height=4,
        control_hz=80.0,
    )


class FakePolicy(policy_pb2_grpc.PolicyServiceServicer):
    """Records requests; answers chunk i with actions = state[0] + i + 0.1·(step, column)."""

    def __init__(self) -> None:
        self.desc = description()
        self.requests: list[policy_pb2.ActRequest] = []
        self.loads: list[policy_pb2.LoadRequest] = []
        self.index = 0
        self.resets = 0
        self.bad_reply = False

    def Load(self, request, context):  # noqa: N802
        self.loads.append(request)
        if not request.checkpoint.endswith(".safetensors"):
            context.abort(grpc.StatusCode.NOT_FOUND, f"no checkpoint at {request.checkpoint}")
        return self.desc

    def Describe(self, request, context):  # noqa: N802
        return self.desc

    def Reset(self, request, context):  # noqa: N802
        self.resets += 1
        self.index = 0
        return policy_pb2.PolicyResetReply()

    def _chunk(self, request: policy_pb2.ActRequest, context) -> policy_pb2.ActionChunk:
        self.requests.append(request)
        if len(request.state) != STATE_DIM:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "ActRequest.state has the wrong length")
        base = request.state[0] + self.index
        grid = np.add.outer(np.arange(STEPS), np.arange(ACTION_DIM)) * 0.1 + base
        steps = STEPS - 1 if self.bad_reply else STEPS
        chunk = policy_pb2.ActionChunk(
            actions=grid.ravel().tolist(),
            steps=steps,
            dim=ACTION_DIM,
            observation_time=request.time,
            perception_seconds=0.25,
            inference_seconds=0.125,
            index=self.index,
        )
        self.index += 1
        return chunk

    def Act(self, request, context):  # noqa: N802
        return self._chunk(request, context)

    def ActStream(self, request_iterator, context):  # noqa: N802
        for request in request_iterator:
            yield self._chunk(request, context)


@pytest.fixture
def served() -> Iterator[tuple[FakePolicy, PolicyClient]]:
    servicer = FakePolicy()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2), options=list(GRPC_OPTIONS))
    policy_pb2_grpc.add_PolicyServiceServicer_to_server(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    client = PolicyClient(f"127.0.0.1:{port}", timeout=10)
    client.wait_ready(10)
    yield servicer, client
    client.close()
    server.stop(0).wait()


def camera_inputs() -> dict:
    rng = np.random.default_rng(3)
    return {
        "rgb": rng.integers(0, 256, size=(4, 6, 3), dtype=np.uint8),
        "depth": rng.uniform(0.3, 2.0, size=(4, 6)).astype(np.float32),
        "segmentation": rng.integers(0, 3, size=(4, 6)).astype(np.uint16),
        "intrinsics": (5.0, 5.5, 2.5, 1.5),
        "camera_to_base": ([0.3, 1.1, 0.6], [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]),
    }


def test_describe_load_reset(served) -> None:
    servicer, client = served
    desc = client.describe()
    assert (desc.protocol, desc.state_dim, desc.action_dim) == (PROTOCOL, STATE_DIM, ACTION_DIM)
    loaded = client.load("/ckpt/policy.safetensors", "/tasks/reach.toml", reference="/ref.bin")
    assert loaded.task == "reach"
    assert servicer.loads[-1].checkpoint == "/ckpt/policy.safetensors"
    assert servicer.loads[-1].spec == "/tasks/reach.toml"
    assert servicer.loads[-1].reference == "/ref.bin"
    client.reset()
    assert servicer.resets == 1


def test_act_marshals_the_camera_observation_exactly(served) -> None:
    servicer, client = served
    cam = camera_inputs()
    state = np.arange(STATE_DIM, dtype=np.float64) + 1.0
    chunk = client.act(state, time=0.5, camera="front", **cam)
    assert chunk.actions.shape == (STEPS, ACTION_DIM) and chunk.actions.dtype == np.float32
    expected = np.add.outer(np.arange(STEPS), np.arange(ACTION_DIM)) * 0.1 + 1.0
    np.testing.assert_allclose(chunk.actions, expected, rtol=1e-6)
    assert (chunk.observation_time, chunk.perception_seconds, chunk.inference_seconds) == (
        0.5,
        0.25,
        0.125,
    )
    assert chunk.index == 0

    (request,) = servicer.requests
    np.testing.assert_array_equal(request.state, state.astype(np.float32))
    assert request.time == 0.5 and request.camera.camera == "front"
    np.testing.assert_array_equal(
        image_array(request.camera.rgb, "rgb", width=6, height=4), cam["rgb"]
    )
    np.testing.assert_array_equal(depth_metres(request.camera.depth), cam["depth"])
    np.testing.assert_array_equal(image_array(request.camera.segmentation), cam["segmentation"])
    k = request.intrinsics
    assert (k.fx, k.fy, k.cx, k.cy) == cam["intrinsics"]
    pose = pose_matrix(request.camera_to_base)
    np.testing.assert_allclose(pose[:3, 3], cam["camera_to_base"][0])
    np.testing.assert_allclose(pose[:3, :3], matrix_from_quaternion(cam["camera_to_base"][1]))
    assert not request.HasField("descriptors")


def test_act_accepts_a_camera_matrix_a_4x4_pose_and_millimetre_depth(served) -> None:
    servicer, client = served
    cam = camera_inputs()
    matrix = np.array([[5.0, 0, 2.5], [0, 5.5, 1.5], [0, 0, 1]])
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.3]
    depth_mm = (cam["depth"] * 1000).astype(np.uint16)
    client.act(
        np.zeros(STATE_DIM), rgb=cam["rgb"], depth=depth_mm, intrinsics=matrix, camera_to_base=pose
    )
    request = servicer.requests[-1]
    assert request.camera.depth.format == 3  # PIXEL_FORMAT_DEPTH_U16_MILLIMETRES
    np.testing.assert_array_equal(image_array(request.camera.depth), depth_mm)
    assert (request.intrinsics.fx, request.intrinsics.cy) == (5.0, 1.5)
    assert list(request.camera_to_base.orientation) == [0.0, 0.0, 0.0, 1.0]


def test_act_with_descriptors(served) -> None:
    servicer, client = served
    d = np.random.default_rng(0).normal(size=(K, K + 3)).astype(np.float32)
    client.act(np.zeros(STATE_DIM), descriptors=d)
    request = servicer.requests[-1]
    assert request.descriptors.keypoints == K
    np.testing.assert_array_equal(np.reshape(request.descriptors.values, (K, K + 3)), d)
    assert not request.HasField("camera")


@pytest.mark.parametrize(
    ("camera", "kwargs", "message"),
    [
        (False, {"state": np.zeros(3)}, "state has 3 values, the policy's state_dim is 8"),
        (False, {"state": [np.nan] + [0] * 7}, r"state\[0\] is not finite"),
        (False, {}, "the policy reads keypoint descriptors: pass rgb, depth"),
        (False, {"descriptors": np.zeros((K, K))}, r"descriptors has shape \(5, 5\).*\(5, 8\)"),
        (False, {"depth": np.ones((4, 6), np.float32)}, "depth given without rgb"),
        (False, {"time": -1.0, "descriptors": np.zeros((K, K + 3))}, "time is -1.0"),
        (True, {"depth": None}, "rgb given without depth"),
        (True, {"intrinsics": None}, "needs intrinsics and camera_to_base"),
        (True, {"rgb": np.zeros((5, 6, 3), np.uint8)}, r"rgb is 6×5 \(width×height\).*on 6×4"),
        (True, {"rgb": np.zeros((4, 6, 3), np.float32)}, "rgb: expected uint8"),
        (True, {"depth": np.ones((4, 5), np.float32)}, r"depth has shape \(4, 5\)"),
        (True, {"intrinsics": (0, 1, 2, 3)}, "intrinsics: fx, fy, cx, cy"),
        (True, {"camera_to_base": ([0, 0], [0, 0, 0, 1])}, "camera_to_base.position has 2"),
        (True, {"camera_to_base": ([0, 0, 0], [0, 0, 0, 2])}, "has norm 2.0"),
    ],
)
def test_bad_inputs_raise_before_anything_is_sent(served, camera, kwargs, message) -> None:
    servicer, client = served
    args = {"state": np.zeros(STATE_DIM), **(camera_inputs() if camera else {}), **kwargs}
    client.describe()
    with pytest.raises(ValueError, match=message):
        client.act(**args)
    assert servicer.requests == []


def test_server_errors_are_policy_errors_with_the_status(served) -> None:
    _, client = served
    with pytest.raises(PolicyError) as error:
        client.load("/nowhere", "/spec.toml")
    assert error.value.code == grpc.StatusCode.NOT_FOUND
    assert error.value.rpc == "Load"
    assert str(error.value) == "PolicyService.Load failed: NOT_FOUND: no checkpoint at /nowhere"


def test_a_malformed_chunk_is_a_policy_error(served) -> None:
    servicer, client = served
    servicer.bad_reply = True
    with pytest.raises(
        PolicyError, match=r"ActionChunk.actions has 12 values, steps × dim is 2 × 4"
    ):
        client.act(np.zeros(STATE_DIM), descriptors=np.zeros((K, K + 3)))


def test_act_stream_answers_every_request_in_order(served) -> None:
    servicer, client = served
    client.reset()
    inputs = [
        ActInput(state=np.full(STATE_DIM, i), time=i / 80, **camera_inputs()) for i in range(4)
    ]
    inputs.append({"state": np.full(STATE_DIM, 4.0), "descriptors": np.zeros((K, K + 3))})
    chunks = list(client.act_stream(iter(inputs)))
    assert [c.index for c in chunks] == [0, 1, 2, 3, 4]
    for i, c in enumerate(chunks):
        assert c.observation_time == pytest.approx(i / 80 if i < 4 else 0.0)
        assert c.actions[0, 0] == pytest.approx(2 * i)  # state[0] + index
    assert len(servicer.requests) == 5


def test_act_stream_raises_a_bad_input_in_the_callers_thread(served) -> None:
    _, client = served
    inputs = [
        ActInput(state=np.zeros(STATE_DIM), descriptors=np.zeros((K, K + 3))),
        ActInput(state=np.zeros(2)),
    ]
    got = []
    with pytest.raises(ValueError, match="state has 2 values"):
        for chunk in client.act_stream(inputs):
            got.append(chunk)
    assert len(got) == 1


def test_no_server_is_a_policy_error_unavailable() -> None:
    client = PolicyClient("127.0.0.1:1", timeout=2)
    with pytest.raises(PolicyError) as error:
        client.describe()
    assert error.value.code in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED)
    with pytest.raises(PolicyError, match=r"no PolicyService at 127\.0\.0\.1:1 within 0\.5 s"):
        client.wait_ready(0.5)
    client.close()
