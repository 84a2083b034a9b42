"""Frames of a robot demonstration above a human one of the same task (a PNG grid).

    python3 docs/results/human_demonstrations_figure.py \
        /tmp/skil-human-demos/pick_mouse-robot /tmp/skil-human-demos/pick_mouse-human \
        --episode 0 --columns 6 --out docs/results/human_demonstrations_pick_mouse.png

Each DIR is a dataset from `skil collect` (the second with `--embodiment human`); each row
shows evenly spaced frames of one episode, labelled with the embodiment and the frame index.
Reads the safetensors files with the standard library and NumPy.
"""

import argparse
import json
import struct
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw


def read_rgb(path: Path) -> np.ndarray:
    """The `rgb` tensor [T, H, W, 3] of an episode file."""
    data = path.read_bytes()
    (size,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + size])
    entry = header["rgb"]
    start, end = entry["data_offsets"]
    raw = data[8 + size + start : 8 + size + end]
    return np.frombuffer(raw, dtype=np.uint8).reshape(entry["shape"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", type=Path)
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--columns", type=int, default=6)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    rows = []
    for folder in args.datasets:
        meta = json.loads((folder / "meta.json").read_text())
        entry = meta["episodes"][args.episode]
        rgb = read_rgb(folder / entry["file"])
        picks = np.linspace(0, len(rgb) - 1, args.columns).round().astype(int)
        tiles = []
        for t in picks:
            tile = Image.fromarray(rgb[t])
            ImageDraw.Draw(tile).text(
                (3, 2), f"{entry['embodiment']} t={t}", fill=(255, 255, 255)
            )
            tiles.append(np.asarray(tile))
        rows.append(np.concatenate(tiles, axis=1))
    Image.fromarray(np.concatenate(rows, axis=0)).save(args.out)


if __name__ == "__main__":
    main()
