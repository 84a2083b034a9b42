"""How often MetaWorld's scripted policies succeed through the adapter (no rendering).

    python python/scripts/expert_success_rates.py [--episodes 20] [TASK ...]

Runs ``MetaWorldServer.reset/expert_action/step`` (what the gRPC server runs, without the
camera) on instances 0..episodes-1 of each split and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from skil_bridge import metaworld as mw
from skil_bridge.proto import types_pb2


def rate(server: mw.MetaWorldServer, split: int, episodes: int) -> tuple[int, list[int]]:
    """Successes over instances 0..episodes-1 and the instances that failed."""
    failed = []
    for instance in range(episodes):
        server.reset(instance, split, instance, 0)
        for _ in range(server.description.max_steps):
            if server.step(server.expert_action(), np.zeros(0)).success:
                break
        else:
            failed.append(instance)
    return episodes - len(failed), failed


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("tasks", nargs="*", default=list(mw.PAPER_TASKS))
    args = parser.parse_args(argv)
    print("| task | train | test | failed instances (train; test) |\n|---|---|---|---|")
    for task in args.tasks:
        server = mw.MetaWorldServer(task, size=16)
        try:
            train, train_failed = rate(server, types_pb2.SPLIT_TRAIN, args.episodes)
            test, test_failed = rate(server, types_pb2.SPLIT_TEST, args.episodes)
        finally:
            server.close()
        n = args.episodes
        print(f"| {task} | {train}/{n} | {test}/{n} | {train_failed}; {test_failed} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
