"""Draws a tracker's tracks beside the ground truth on frames of one episode (a PNG strip).

    python3 docs/results/tracking_figure.py DIR --tracker lucas-kanade --episode 0 \
        --frames 0,30,60,90 --out docs/results/tracking_grasp_cup_handle.png

DIR is a dataset on which `skil track SPEC --dataset DIR` has run with the tracker and with
`--tracker ground-truth`. Ground truth: green rings (dashed grey where the point is hidden).
The tracker: red dots where it sees the point, grey crosses where it has lost it, joined to the
truth by a line. Reads the safetensors files with the standard library and NumPy.
"""

import argparse
import json
import struct
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

DTYPES = {"U8": np.uint8, "U16": np.uint16, "U32": np.uint32, "F32": np.float32}


def read_safetensors(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """The named tensors of a safetensors file."""
    data = path.read_bytes()
    (size,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + size])
    out = {}
    for name in names:
        entry = header[name]
        start, end = entry["data_offsets"]
        raw = data[8 + size + start : 8 + size + end]
        out[name] = np.frombuffer(raw, dtype=DTYPES[entry["dtype"]]).reshape(
            entry["shape"]
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--tracker", default="lucas-kanade")
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--frames", default="0,20,40,60")
    parser.add_argument("--scale", type=int, default=3)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()

    name = f"episode_{args.episode:05d}"
    rgb = read_safetensors(args.dataset / f"{name}.safetensors", ["rgb"])["rgb"]
    keys = [f"{name}.uv", f"{name}.visible"]
    tracked = read_safetensors(
        args.dataset / "tracks" / f"{args.tracker}.safetensors", keys
    )
    truth = read_safetensors(args.dataset / "tracks" / "ground-truth.safetensors", keys)
    frames = [min(int(f), rgb.shape[0] - 1) for f in args.frames.split(",")]
    s = args.scale
    tiles = []
    for t in frames:
        tile = Image.fromarray(rgb[t]).resize(
            (rgb.shape[2] * s, rgb.shape[1] * s), Image.Resampling.NEAREST
        )
        draw = ImageDraw.Draw(tile)
        for i in range(tracked[keys[0]].shape[1]):
            gu, gv = truth[keys[0]][t, i] * s + s / 2
            tu, tv = tracked[keys[0]][t, i] * s + s / 2
            seen = truth[keys[1]][t, i] == 1
            draw.ellipse(
                (gu - 6, gv - 6, gu + 6, gv + 6),
                outline=(0, 200, 0) if seen else (150, 150, 150),
                width=2,
            )
            draw.line((gu, gv, tu, tv), fill=(255, 255, 0), width=1)
            if tracked[keys[1]][t, i] == 1:
                draw.ellipse((tu - 3, tv - 3, tu + 3, tv + 3), fill=(230, 0, 0))
            else:
                draw.line(
                    (tu - 4, tv - 4, tu + 4, tv + 4), fill=(120, 120, 120), width=2
                )
                draw.line(
                    (tu - 4, tv + 4, tu + 4, tv - 4), fill=(120, 120, 120), width=2
                )
        draw.text((6, 6), f"frame {t}", fill=(255, 255, 255))
        tiles.append(tile)
    strip = Image.new("RGB", (sum(t.width for t in tiles), tiles[0].height))
    x = 0
    for tile in tiles:
        strip.paste(tile, (x, 0))
        x += tile.width
    args.out.parent.mkdir(parents=True, exist_ok=True)
    strip.save(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
