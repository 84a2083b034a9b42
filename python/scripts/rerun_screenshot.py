"""Takes a picture of a `skil` run in the rerun viewer, as README's recording picture is made.

Starts a headless viewer (`rerun --headless`, which renders offscreen, on a software driver
where there is no GPU), runs the given `skil` command streaming into it with
`--rerun-connect`, then saves the viewer's screen:

    python3 python/scripts/rerun_screenshot.py docs/results/rerun_eval.png -- \
        target/release/skil eval tasks/metaworld/button_press.toml \
        --checkpoint runs/button_press/policy/best.safetensors --episodes 1 --split test

Needs `pip install rerun-sdk==0.36.3` and a skil built with `--features rerun`.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path

from rerun.experimental import ViewerClient


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_listening(port: int, seconds: float) -> None:
    """Waits until something accepts connections on `port`."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"the viewer did not listen on port {port} within {seconds} s")


def main() -> int:
    """Runs the command into a headless viewer and saves its screen."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--size", default="1600x1000", help="viewer size in points")
    parser.add_argument("--settle", type=float, default=5.0, help="seconds to let it render")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- skil COMMAND ...")
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the skil command after --")
    port = free_port()
    viewer = subprocess.Popen(
        [
            "rerun",
            "--headless",
            "--port",
            str(port),
            "--window-size",
            args.size,
            "--hide-welcome-screen",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_listening(port, 60)
        run = subprocess.run([*command, "--rerun-connect", f"127.0.0.1:{port}"], check=False)
        if run.returncode != 0:
            print(f"the command failed with status {run.returncode}", file=sys.stderr)
            return run.returncode
        time.sleep(args.settle)
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        client.save_screenshot(str(args.out.resolve()))
        deadline = time.monotonic() + 30
        while not args.out.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        print(f"wrote {args.out}" if args.out.exists() else "the viewer wrote no screenshot")
        return 0 if args.out.exists() else 1
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)


if __name__ == "__main__":
    sys.exit(main())
