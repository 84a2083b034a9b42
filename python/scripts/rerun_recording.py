"""Reads a `.rrd` recording with the rerun SDK and checks the streams it holds.

`skil collect|eval|keypoints|train|run --rerun FILE.rrd` writes such files; this is the
independent reader the CLI test uses (the SDK's own decoder, not ours):

    python3 python/scripts/rerun_recording.py FILE.rrd \
        --require world/camera/image/rgb:Image:10 --require 'world/robot/*:Transform3D'

Each `--require ENTITY:ARCHETYPE[:MIN_ROWS]` asks for at least MIN_ROWS rows (default 1) of that
archetype at ENTITY; an ENTITY ending in `/*` matches any entity below it. The script prints
every entity with its archetypes and row counts, and exits 1 when a requirement is not met.
Needs `pip install rerun-sdk==0.36.*` (the version of the Rust SDK that wrote the file).
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict

from rerun.experimental import RrdReader


def streams(path: str) -> dict[str, dict[str, int]]:
    """Entity path (without the leading slash) → archetype → rows, summed over chunks."""
    store = RrdReader(path).stream().collect()
    out: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for line in store.summary().splitlines():
        entity, rest = line.split(" rows=", 1)
        rows = int(rest.split(" ", 1)[0])
        cols = ast.literal_eval(rest.split(" cols=", 1)[1])
        archetypes = {c.split(":", 1)[0] for c in cols if ":" in c}
        for archetype in archetypes:
            out[entity.lstrip("/")][archetype] += rows
    return out


def matches(pattern: str, entity: str) -> bool:
    """Whether `entity` is `pattern`, or lies below it when the pattern ends in `/*`."""
    if pattern.endswith("/*"):
        return entity.startswith(pattern[:-1])
    return entity == pattern


def check(found: dict[str, dict[str, int]], requirement: str) -> str | None:
    """None when the requirement holds, else what is missing."""
    parts = requirement.split(":")
    if len(parts) not in (2, 3):
        return f"{requirement}: expected ENTITY:ARCHETYPE[:MIN_ROWS]"
    pattern, archetype = parts[0], parts[1]
    least = int(parts[2]) if len(parts) == 3 else 1
    rows = max(
        (a.get(archetype, 0) for e, a in found.items() if matches(pattern, e)),
        default=0,
    )
    if rows < least:
        return f"{pattern}: {rows} rows of {archetype}, expected at least {least}"
    return None


def main() -> int:
    """Prints the streams of the recording and checks the requirements."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rrd", help="the recording")
    parser.add_argument("--require", action="append", default=[], metavar="ENTITY:ARCHETYPE[:MIN]")
    args = parser.parse_args()
    found = streams(args.rrd)
    for entity in sorted(found):
        listed = ", ".join(f"{a} ×{n}" for a, n in sorted(found[entity].items()))
        print(f"{entity}: {listed}")
    missing = [m for r in args.require if (m := check(found, r)) is not None]
    for m in missing:
        print(f"missing: {m}", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
