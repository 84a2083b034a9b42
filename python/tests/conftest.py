"""Shared helpers: env servers in a subprocess or in-process, and EnvService stubs."""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import grpc
import pytest

from skil_bridge.proto import GRPC_OPTIONS, env_pb2_grpc

PYTHON_DIR = Path(__file__).resolve().parents[1]
READY = re.compile(r"^skil_bridge: serving (\S+) on (\S+)$")


@dataclass
class ServerProcess:
    """A server started with ``python ...``: its process, address and stderr lines."""

    proc: subprocess.Popen
    address: str
    task: str
    lines: list[str] = field(default_factory=list)
    _queue: queue.Queue = field(default_factory=queue.Queue)

    def stub(self) -> env_pb2_grpc.EnvServiceStub:
        """An EnvService stub on a fresh channel."""
        channel = grpc.insecure_channel(self.address, options=list(GRPC_OPTIONS))
        return env_pb2_grpc.EnvServiceStub(channel)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 20.0) -> int:
        """Send ``sig`` and return the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.proc.wait(timeout=timeout)

    def stderr(self) -> str:
        """Everything the process wrote to stderr so far."""
        while True:
            try:
                line = self._queue.get_nowait()
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
        return "".join(self.lines)


def start_server(args: Sequence[str], timeout: float = 120.0) -> ServerProcess:
    """Start ``python ARGS --port 0`` and wait for its ready line on stderr."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, *args, "--port", "0"],
        cwd=PYTHON_DIR,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    lines: queue.Queue = queue.Queue()

    def pump() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    seen: list[str] = []
    while True:
        try:
            line = lines.get(timeout=timeout)
        except queue.Empty:
            proc.kill()
            raise AssertionError(
                f"no ready line within {timeout} s from {args}:\n{''.join(seen)}"
            ) from None
        if line is None:
            raise AssertionError(
                f"{args} exited with {proc.wait()} before serving:\n{''.join(seen)}"
            )
        seen.append(line)
        match = READY.match(line.rstrip("\n"))
        if match:
            return ServerProcess(proc, match.group(2), match.group(1), seen, lines)


@pytest.fixture
def reach_process() -> Iterator[ServerProcess]:
    """``python -m skil_bridge.envs.reach`` in a subprocess, stopped with SIGTERM afterwards."""
    server = start_server(["-m", "skil_bridge.envs.reach"])
    yield server
    if server.proc.poll() is None:
        server.stop()
