"""The fault-injection flags of ``python -m skil_bridge.envs.reach`` do what --help says."""

from __future__ import annotations

import math
import time

import grpc
import pytest
from conftest import start_server

from skil_bridge.proto import env_pb2
from skil_bridge.validation import ProtocolError, check_observation

MODULE = ["-m", "skil_bridge.envs.reach"]
ZERO = env_pb2.StepRequest(action=[0, 0, 0, 0])


def test_die_at_step_exits_with_status_3_counting_steps_over_the_process_life() -> None:
    server = start_server([*MODULE, "--die-at-step", "4"])
    stub = server.stub()
    stub.Reset(env_pb2.ResetRequest(seed=0), timeout=10)
    stub.Step(ZERO, timeout=10)
    stub.Step(ZERO, timeout=10)
    stub.Reset(env_pb2.ResetRequest(seed=1), timeout=10)  # a new episode does not restart the count
    with pytest.raises(grpc.RpcError) as error:
        stub.Step(env_pb2.StepRequest(action=[0, 0]), timeout=10)  # invalid ones count too
    assert error.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    with pytest.raises(grpc.RpcError) as error:
        stub.Step(ZERO, timeout=10)
    assert error.value.code() == grpc.StatusCode.UNAVAILABLE
    assert server.proc.wait(timeout=10) == 3
    assert "--die-at-step 4: exiting with status 3" in server.stderr()

    # A server started again without the flag behaves.
    again = start_server(MODULE)
    try:
        stub = again.stub()
        stub.Reset(env_pb2.ResetRequest(seed=0), timeout=10)
        for _ in range(6):
            stub.Step(ZERO, timeout=10)
    finally:
        assert again.stop() == 0


def test_hang_at_step_never_answers_and_still_exits_on_sigterm() -> None:
    server = start_server([*MODULE, "--hang-at-step", "2"])
    stub = server.stub()
    stub.Reset(env_pb2.ResetRequest(seed=0), timeout=10)
    stub.Step(ZERO, timeout=10)
    started = time.monotonic()
    with pytest.raises(grpc.RpcError) as error:
        stub.Step(ZERO, timeout=1.5)
    assert error.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED
    assert time.monotonic() - started >= 1.4
    assert server.proc.poll() is None  # alive, just not answering
    assert server.stop(timeout=15) == 0


@pytest.mark.parametrize(
    ("kind", "field"),
    [
        ("nan-state", "Observation.robot.state[0] is nan"),
        ("wrong-image-size", "Observation.cameras[0].rgb is 64×63 (width×height), expected 64×64"),
    ],
)
def test_bad_observation_at_step(kind: str, field: str) -> None:
    server = start_server([*MODULE, "--bad-observation-at-step", "2", "--bad-kind", kind])
    try:
        stub = server.stub()
        desc = stub.Describe(env_pb2.DescribeRequest(), timeout=10)
        stub.Reset(env_pb2.ResetRequest(seed=0), timeout=10)
        check_observation(stub.Step(ZERO, timeout=10).observation, desc)
        bad = stub.Step(ZERO, timeout=10).observation
        with pytest.raises(ProtocolError) as error:
            check_observation(bad, desc)
        assert field in str(error.value)
        if kind == "nan-state":
            assert math.isnan(bad.robot.state[0])
            assert len(bad.robot.state) == 4
        else:
            assert (bad.cameras[0].rgb.width, bad.cameras[0].rgb.height) == (64, 63)
            assert len(bad.cameras[0].rgb.data) == 64 * 63 * 3
        check_observation(stub.Step(ZERO, timeout=10).observation, desc)  # only that step
    finally:
        assert server.stop() == 0
