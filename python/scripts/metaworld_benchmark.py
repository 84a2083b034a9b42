"""Measure the MetaWorld server: step and render times, and the scripted expert's success rate.

The env's own step time and the render time of one observation are timed in-process; the
expert's success rate is measured through ``python -m skil_bridge.metaworld`` over gRPC.

    python python/scripts/metaworld_benchmark.py [--task button-press-v3] [--size 128]
        [--episodes 20] [--split test]

Prints a Markdown report (the numbers in python/README.md come from it).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time

import numpy as np

from skil_bridge import metaworld as mw
from skil_bridge.proto import env_pb2, types_pb2
from skil_bridge.server import frame_message
from skil_bridge.testing import launch


def _ms(samples: list[float]) -> str:
    return f"{statistics.median(samples) * 1e3:.2f} ms (mean {statistics.fmean(samples) * 1e3:.2f})"


def in_process(task: str, size: int, steps: int, shadow_size: int) -> list[str]:
    """Time env.step, the camera render and observe() + message building in this process."""
    server = mw.MetaWorldServer(task, size=size, shadow_size=shadow_size)
    try:
        server.reset(0, types_pb2.SPLIT_TRAIN, 0, 0)
        server.observe()  # the first render creates the OpenGL context
        env_step, render, observe, message = [], [], [], []
        for _ in range(steps):
            action = server.expert_action()
            t0 = time.perf_counter()
            server.step(action, np.zeros(0))
            t1 = time.perf_counter()
            server.camera.render(server.data)
            t2 = time.perf_counter()
            frame = server.observe()
            t3 = time.perf_counter()
            frame_message(frame, server.description.cameras, 0.0).SerializeToString()
            t4 = time.perf_counter()
            env_step.append(t1 - t0)
            render.append(t2 - t1)
            observe.append(t3 - t2)
            message.append(t4 - t3)
            if server.env.curr_path_length >= server.env.max_path_length:
                server.reset(1, types_pb2.SPLIT_TRAIN, 0, 0)
    finally:
        server.close()
    return [
        f"| MetaWorld `env.step` (5 physics steps) | {_ms(env_step)} |",
        f"| render RGB + depth + segmentation, {size}², shadow map {shadow_size} | {_ms(render)} |",
        f"| `observe()` (render + labels, joints, poses) | {_ms(observe)} |",
        f"| building + serialising the StepReply | {_ms(message)} |",
    ]


def through_server(task: str, size: int, episodes: int, split: int) -> list[str]:
    """Run the scripted expert through ``python -m skil_bridge.metaworld`` over gRPC."""
    server = launch(["-m", "skil_bridge.metaworld", "--task", task, "--size", str(size)])
    rows, round_trips, successes, lengths = [], [], 0, []
    try:
        stub = server.stub()
        desc = stub.Describe(env_pb2.DescribeRequest(), timeout=60)
        for seed in range(episodes):
            reply = stub.Reset(env_pb2.ResetRequest(seed=seed, split=split), timeout=60)
            steps = 0
            while not (reply.success or reply.terminated or reply.truncated):
                action = stub.ExpertAction(env_pb2.ExpertActionRequest(), timeout=60).action
                t0 = time.perf_counter()
                reply = stub.Step(env_pb2.StepRequest(action=action), timeout=60)
                round_trips.append(time.perf_counter() - t0)
                steps += 1
            successes += reply.success
            lengths.append(steps)
            rows.append(f"| {seed} | {'yes' if reply.success else 'no'} | {steps} |")
    finally:
        server.stop()
    split_name = types_pb2.Split.Name(split)
    return [
        f"Expert through the server: **{successes}/{episodes}** successes on {desc.task} "
        f"({split_name}, seeds 0..{episodes - 1}, instance drawn from the seed, success ends the "
        f"episode, cap {desc.max_steps} steps); median {statistics.median(lengths):.0f} steps; "
        f"Step round trip (client-measured, incl. rendering) {_ms(round_trips)}.",
        "",
        "| seed | success | steps |",
        "|---|---|---|",
        *rows,
    ]


def main(argv: list[str] | None = None) -> int:
    """Print the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="button-press-v3")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--steps", type=int, default=300, help="steps timed in-process")
    parser.add_argument("--split", choices=["train", "test"], default="test")
    args = parser.parse_args(argv)
    split = types_pb2.SPLIT_TEST if args.split == "test" else types_pb2.SPLIT_TRAIN
    print(f"## {args.task}, camera corner, {args.size}², MUJOCO_GL={mw.GL_BACKEND}")
    print(f"\n{platform.processor() or platform.machine()}, Python {platform.python_version()}\n")
    print("| what | median (mean) |\n|---|---|")
    print("\n".join(in_process(args.task, args.size, args.steps, 1024)))
    print(in_process(args.task, args.size, 50, 0)[1].replace("shadow map 0", "no shadows"))
    print()
    print("\n".join(through_server(args.task, args.size, args.episodes, split)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
