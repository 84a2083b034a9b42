"""Start an env server in a subprocess and wait until it serves (for tests and scripts).

>>> server = launch(["-m", "skil_bridge.envs.reach"])   # python -m ... --port 0
>>> stub = server.stub()                                 # an EnvService stub
>>> server.stop()                                        # SIGTERM; returns the exit status
"""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import grpc

from skil_bridge.proto import GRPC_OPTIONS, env_pb2_grpc

#: The line a server prints to stderr once it accepts connections.
READY = re.compile(r"^skil_bridge: serving (\S+) on (\S+)$")


@dataclass
class LaunchedServer:
    """A server process started by ``launch``: its process, address, task and stderr."""

    proc: subprocess.Popen
    address: str
    task: str
    lines: list[str] = field(default_factory=list)
    _queue: queue.Queue = field(default_factory=queue.Queue)

    def stub(self) -> env_pb2_grpc.EnvServiceStub:
        """An EnvService stub on a fresh channel to the server."""
        channel = grpc.insecure_channel(self.address, options=list(GRPC_OPTIONS))
        return env_pb2_grpc.EnvServiceStub(channel)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 20.0) -> int:
        """Send ``sig`` (if the process still runs) and return its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise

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


def launch(
    args: Sequence[str], timeout: float = 120.0, cwd: str | Path | None = None
) -> LaunchedServer:
    """Run ``python ARGS --port 0`` and wait for its ready line (AssertionError on failure)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, *args, "--port", "0"],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    lines: queue.Queue = queue.Queue()

    def pump() -> None:
        # Keeps reading so a chatty server never blocks on a full pipe.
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
                f"no ready line within {timeout} s from {list(args)}:\n{''.join(seen)}"
            ) from None
        if line is None:
            raise AssertionError(
                f"{list(args)} exited with {proc.wait()} before serving:\n{''.join(seen)}"
            )
        seen.append(line)
        match = READY.match(line.rstrip("\n"))
        if match:
            return LaunchedServer(proc, match.group(2), match.group(1), seen, lines)
