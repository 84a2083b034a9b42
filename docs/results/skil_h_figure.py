"""Success rates with 95 % intervals of `skil eval` reports, as a bar chart (PNG).

    python3 docs/results/skil_h_figure.py --out docs/results/skil_h_pick_mouse.png \
        "10R+0H=/tmp/skil-h/pick_mouse/skil_h_ground-truth_0h/eval_test/report.json" \
        "10R+20H=/tmp/skil-h/pick_mouse/skil_h_ground-truth_20h/eval_test/report.json"

Each argument is LABEL=REPORT; the first cell of each report is drawn (its success share and
Wilson interval as `skil eval` computed them).
"""

import argparse
import json
from pathlib import Path

from PIL import Image, ImageDraw

W, H, MARGIN = 640, 360, 50


def cell(report: Path) -> tuple[float, float, float]:
    """Success share and its interval of the report's first cell."""
    c = json.loads(report.read_text())["cells"][0]
    return c["rate"], c["ci95"][0], c["ci95"][1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bars", nargs="+", help="LABEL=REPORT")
    parser.add_argument("--title", default="")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    bars = []
    for b in args.bars:
        label, path = b.split("=", 1)
        bars.append((label, *cell(Path(path))))
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    d.text((MARGIN, 10), args.title, fill="black")
    top, bottom = 30, H - MARGIN
    d.line([(MARGIN, top), (MARGIN, bottom), (W - 10, bottom)], fill="black")
    for pct in range(0, 101, 25):
        y = bottom - (bottom - top) * pct / 100
        d.line([(MARGIN - 4, y), (MARGIN, y)], fill="black")
        d.text((8, y - 6), f"{pct} %", fill="black")
    slot = (W - 10 - MARGIN) / len(bars)
    for i, (label, rate, lo, hi) in enumerate(bars):
        x0 = MARGIN + i * slot + slot * 0.2
        x1 = MARGIN + (i + 1) * slot - slot * 0.2
        y = bottom - (bottom - top) * rate
        d.rectangle([x0, y, x1, bottom], fill=(70, 110, 170), outline="black")
        xm = (x0 + x1) / 2
        ylo = bottom - (bottom - top) * lo
        yhi = bottom - (bottom - top) * hi
        d.line([(xm, ylo), (xm, yhi)], fill="black", width=2)
        d.line([(xm - 6, ylo), (xm + 6, ylo)], fill="black")
        d.line([(xm - 6, yhi), (xm + 6, yhi)], fill="black")
        d.text((x0, bottom + 6), label, fill="black")
        d.text((x0, y - 14), f"{rate * 100:.0f} %", fill="black")
    img.save(args.out)


if __name__ == "__main__":
    main()
