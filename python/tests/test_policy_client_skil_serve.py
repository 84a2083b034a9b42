"""PolicyClient against the real ``skil serve``.

Skipped unless SKIL_BIN (the skil binary), SKIL_CHECKPOINT and SKIL_SPEC are set; then it runs
``$SKIL_BIN serve $SKIL_CHECKPOINT --spec $SKIL_SPEC --port N`` and checks that ``act`` returns
a chunk of the described shape with finite values.
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
from collections.abc import Iterator

import numpy as np
import pytest

from skil_bridge import PolicyClient
from skil_bridge.envs import reach
from skil_bridge.server import CameraSpec

NEEDED = ("SKIL_BIN", "SKIL_CHECKPOINT", "SKIL_SPEC")
pytestmark = pytest.mark.skipif(
    not all(os.environ.get(name) for name in NEEDED),
    reason="set SKIL_BIN, SKIL_CHECKPOINT and SKIL_SPEC to test against `skil serve`",
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def client() -> Iterator[PolicyClient]:
    port = _free_port()
    command = [
        os.environ["SKIL_BIN"],
        "serve",
        os.environ["SKIL_CHECKPOINT"],
        "--spec",
        os.environ["SKIL_SPEC"],
        "--port",
        str(port),
    ]
    proc = subprocess.Popen(command, stdin=subprocess.DEVNULL)
    client = PolicyClient(f"127.0.0.1:{port}", timeout=120)
    try:
        deadline = time.monotonic() + 300  # loading a checkpoint and DINOv2 can take a while
        while True:
            if proc.poll() is not None:
                pytest.fail(f"{command} exited with {proc.returncode} before serving")
            try:
                client.wait_ready(timeout=2)
                break
            except Exception:
                if time.monotonic() > deadline:
                    pytest.fail(f"{command} did not serve within 300 s")
        yield client
    finally:
        client.close()
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_act_returns_a_chunk_of_the_described_shape(client: PolicyClient) -> None:
    desc = client.describe()
    assert desc.protocol == "skil.v1"
    assert desc.action_dim > 0 and desc.state_dim > 0
    client.reset()

    # A plausible observation: the reach env's scene, seen by a camera of the policy's size.
    env = reach.ReachEnv()
    env.reset(seed=0)
    kwargs = {}
    if desc.reads_descriptors:
        w, h = desc.image_width or 64, desc.image_height or 64
        f = 56.0 * w / 64
        camera = CameraSpec(
            "front", w, h, (f, f, (w - 1) / 2, (h - 1) / 2), reach.CAMERA.camera_to_base
        )
        rgb, depth, _ = env.render_images(camera)
        kwargs = {
            "rgb": rgb,
            "depth": depth,
            "intrinsics": camera.intrinsics,
            "camera_to_base": camera.camera_to_base,
        }
    state = np.zeros(desc.state_dim)
    head = [*env.hand, *reach.GRIPPER_DOWN, reach.GRIPPER_MAX_WIDTH]
    state[: min(len(head), desc.state_dim)] = head[: desc.state_dim]

    for i in range(max(2, desc.obs_horizon)):
        chunk = client.act(state, time=i / (desc.control_hz or 80.0), **kwargs)
        assert chunk.actions.shape[1] == desc.action_dim
        assert chunk.actions.shape[0] >= max(1, desc.action_horizon)
        assert np.all(np.isfinite(chunk.actions))
        assert chunk.index == i
        assert chunk.perception_seconds >= 0 and chunk.inference_seconds >= 0
