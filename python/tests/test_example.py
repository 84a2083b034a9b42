"""examples/my_env_server.py (shown in the README) serves, resets and steps."""

from __future__ import annotations

import grpc
import numpy as np
import pytest
from conftest import PYTHON_DIR, content, start_server

from skil_bridge.images import image_array
from skil_bridge.proto import env_pb2
from skil_bridge.validation import check_description, check_observation


def test_example_env_server() -> None:
    server = start_server(["examples/my_env_server.py"])
    try:
        assert server.task == "slide"
        stub = server.stub()
        desc = stub.Describe(env_pb2.DescribeRequest(), timeout=10)
        check_description(desc)
        first = stub.Reset(env_pb2.ResetRequest(seed=5), timeout=10)
        check_observation(first.observation, desc)
        assert content(first) == content(stub.Reset(env_pb2.ResetRequest(seed=5), timeout=10))
        assert first.env_seconds > 0
        xy = np.array(first.observation.robot.state)
        # Push the tile to the goal at (0, 0.6).
        reply = first
        for _ in range(desc.max_steps):
            action = np.clip((np.array([0.0, 0.6]) - xy) / 0.01, -1, 1)
            reply = stub.Step(env_pb2.StepRequest(action=action.tolist()), timeout=10)
            check_observation(reply.observation, desc)
            xy = np.array(reply.observation.robot.state)
            if reply.success:
                break
        assert reply.success
        seg = image_array(reply.observation.cameras[0].segmentation)
        assert 25 <= (seg == 1).sum() <= 49  # 8 cm at 0.8 m with f = 60 px: about 6 px a side
        with pytest.raises(grpc.RpcError) as error:
            stub.ExpertAction(env_pb2.ExpertActionRequest(), timeout=10)
        assert error.value.code() == grpc.StatusCode.UNIMPLEMENTED
    finally:
        assert server.stop() == 0


def test_the_readme_shows_the_example_as_it_is() -> None:
    readme = (PYTHON_DIR / "README.md").read_text()
    example = (PYTHON_DIR / "examples" / "my_env_server.py").read_text()
    assert f"```python\n{example}```" in readme, "update the example in python/README.md"
