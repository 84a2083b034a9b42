"""Shared helpers: env servers in a subprocess (``skil_bridge.testing``)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from skil_bridge.proto import env_pb2
from skil_bridge.testing import LaunchedServer, launch

PYTHON_DIR = Path(__file__).resolve().parents[1]
ServerProcess = LaunchedServer


def start_server(args: Sequence[str], timeout: float = 120.0) -> LaunchedServer:
    """``python ARGS --port 0`` run in python/, once it serves."""
    return launch(args, timeout=timeout, cwd=PYTHON_DIR)


@pytest.fixture
def reach_process() -> Iterator[LaunchedServer]:
    """``python -m skil_bridge.envs.reach`` in a subprocess, stopped with SIGTERM afterwards."""
    server = start_server(["-m", "skil_bridge.envs.reach"])
    yield server
    if server.proc.poll() is None:
        server.stop()


def content(reply: env_pb2.StepReply) -> bytes:
    """A reply's bytes without its timing (``env_seconds`` differs from call to call)."""
    copy = env_pb2.StepReply()
    copy.CopyFrom(reply)
    copy.env_seconds = 0.0
    return copy.SerializeToString()
