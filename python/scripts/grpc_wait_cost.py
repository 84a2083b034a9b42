"""What a gRPC ``Step`` round trip costs outside its handler, by how long the handler took.

The bridge's overhead per MetaWorld step (``framework/bridge/examples/step_overhead.rs``) is the
round trip minus the env's own time. This script separates the transport from the env: a
server (in a subprocess) answers every ``Step`` with the same prebuilt 128² RGB-D +
segmentation reply after a handler that does nothing, sleeps 50 ms, or spins 50 ms, with
grpcio's thread-pool server or its asyncio server, and a Python client reports the round trip
minus the handler's time::

    python3 python/scripts/grpc_wait_cost.py [--calls 120]

Needs ``pip install -e 'python/[metaworld]'`` (the reply is a real MetaWorld frame).
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import time
from concurrent import futures

import grpc
import numpy as np

from skil_bridge.proto import GRPC_OPTIONS, env_pb2, env_pb2_grpc

WAITS = ("none", "sleep", "spin")
SERVERS = ("threads", "asyncio")


def _reply() -> env_pb2.StepReply:
    from skil_bridge.metaworld import MetaWorldServer
    from skil_bridge.server import frame_message

    env = MetaWorldServer("button-press-v3")
    env.reset(0, 0, None, 0)
    env.step(np.zeros(4, np.float32), np.zeros(0))
    reply = env_pb2.StepReply()
    frame_message(env.observe(), env.description.cameras, 0.0, out=reply.observation)
    env.close()
    return reply


def _handler(reply: env_pb2.StepReply, wait: str):
    def step() -> env_pb2.StepReply:
        started = time.perf_counter()
        if wait == "sleep":
            time.sleep(0.05)
        elif wait == "spin":
            while time.perf_counter() - started < 0.05:
                pass
        out = env_pb2.StepReply()
        out.CopyFrom(reply)
        out.env_seconds = time.perf_counter() - started
        return out

    return step


def serve(server: str, port: int, wait: str) -> None:
    """Serve ``Step`` until killed."""
    step = _handler(_reply(), wait)
    address = f"127.0.0.1:{port}"
    if server == "threads":

        class Threads(env_pb2_grpc.EnvServiceServicer):
            def Step(self, request, context):  # noqa: N802
                return step()

        srv = grpc.server(futures.ThreadPoolExecutor(max_workers=1), options=list(GRPC_OPTIONS))
        env_pb2_grpc.add_EnvServiceServicer_to_server(Threads(), srv)
        srv.add_insecure_port(address)
        srv.start()
        print("ready", flush=True)
        srv.wait_for_termination()
        return

    class Loop(env_pb2_grpc.EnvServiceServicer):
        async def Step(self, request, context):  # noqa: N802
            return step()  # blocks the loop on purpose: one call at a time, as an env is

    async def run() -> None:
        srv = grpc.aio.server(options=list(GRPC_OPTIONS))
        env_pb2_grpc.add_EnvServiceServicer_to_server(Loop(), srv)
        srv.add_insecure_port(address)
        await srv.start()
        print("ready", flush=True)
        await srv.wait_for_termination()

    asyncio.run(run())


def measure(port: int, calls: int) -> list[float]:
    """Round trip minus handler time of ``calls`` Step calls, seconds (the first 20 dropped)."""
    channel = grpc.insecure_channel(f"127.0.0.1:{port}", options=list(GRPC_OPTIONS))
    grpc.channel_ready_future(channel).result(timeout=60)
    stub = env_pb2_grpc.EnvServiceStub(channel)
    added = []
    for _ in range(calls + 20):
        started = time.perf_counter()
        reply = stub.Step(env_pb2.StepRequest())
        added.append(time.perf_counter() - started - reply.env_seconds)
    channel.close()
    return added[20:]


def main(argv: list[str] | None = None) -> int:
    """Every server × wait, one after the other; a Markdown table on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=120, help="calls per row (%(default)s)")
    parser.add_argument("--port", type=int, default=50321, help="loopback port (%(default)s)")
    parser.add_argument("--serve", nargs=2, metavar=("SERVER", "WAIT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        serve(args.serve[0], args.port, args.serve[1])
        return 0
    print("| server | handler | added p50 ms | added p99 ms |\n|---|---|---|---|")
    for server in SERVERS:
        for wait in WAITS:
            child = subprocess.Popen(
                [sys.executable, __file__, "--port", str(args.port), "--serve", server, wait],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            try:
                assert child.stdout is not None
                if child.stdout.readline().strip() != "ready":
                    raise RuntimeError(f"the {server} server did not start")
                added = sorted(measure(args.port, args.calls))
            finally:
                child.kill()
                child.wait()
            p50 = statistics.median(added) * 1e3
            p99 = added[min(len(added) - 1, round(0.99 * (len(added) - 1)))] * 1e3
            handler = "returns at once" if wait == "none" else f"{wait}s 50 ms"
            print(f"| {server} | {handler} | {p50:.3f} | {p99:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
