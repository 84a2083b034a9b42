"""A row of evenly spaced frames from an episode GIF, each captioned with its frame index.

The failure pictures in ``docs/results/`` come from ``skil eval ... --gifs``; a GIF does not show
in every Markdown viewer, a strip of frames does::

    python3 python/scripts/gif_strip.py EPISODE.gif OUT.png --frames 6 [--last 79]

``--last`` ends the strip at that frame (default: the GIF's last frame). Needs Pillow.
"""

from __future__ import annotations

import argparse
import sys

from PIL import Image, ImageDraw, ImageSequence

CAPTION_ROWS = 14


def frame_indices(count: int, frames: int, last: int) -> list[int]:
    """``frames`` indices from 0 to ``last`` (inclusive), evenly spaced, within ``count``."""
    last = min(last, count - 1)
    if frames == 1 or last == 0:
        return [last]
    return sorted({round(i * last / (frames - 1)) for i in range(frames)})


def strip(gif: Image.Image, frames: int, last: int | None) -> Image.Image:
    """The captioned strip of ``frames`` frames of ``gif``."""
    images = [f.convert("RGB") for f in ImageSequence.Iterator(gif)]
    picks = frame_indices(len(images), frames, len(images) - 1 if last is None else last)
    width, height = images[0].size
    out = Image.new("RGB", (width * len(picks), height + CAPTION_ROWS), "white")
    draw = ImageDraw.Draw(out)
    for column, index in enumerate(picks):
        out.paste(images[index], (column * width, CAPTION_ROWS))
        draw.text((column * width + 4, 1), f"frame {index}", fill="black")
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: ``gif_strip.py GIF OUT [--frames N] [--last K]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("gif", help="an episode GIF written by `skil eval --gifs`")
    parser.add_argument("out", help="the PNG to write")
    parser.add_argument("--frames", type=int, default=6, help="frames in the strip (%(default)s)")
    parser.add_argument("--last", type=int, default=None, help="the strip's last frame")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error(f"--frames {args.frames}: must be ≥ 1")
    try:
        gif = Image.open(args.gif)
    except OSError as error:
        parser.error(f"{args.gif}: {error}")
    strip(gif, args.frames, args.last).save(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
