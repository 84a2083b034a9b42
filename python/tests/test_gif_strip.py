"""``scripts/gif_strip.py``: which frames it picks and the strip it draws."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

Image = pytest.importorskip("PIL.Image")

_PATH = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "gif_strip.py"
_SPEC = importlib.util.spec_from_file_location("gif_strip", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
gif_strip = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(gif_strip)


def test_indices_are_evenly_spaced_and_end_at_last():
    assert gif_strip.frame_indices(100, 6, 99) == [0, 20, 40, 59, 79, 99]
    assert gif_strip.frame_indices(100, 6, 79) == [0, 16, 32, 47, 63, 79]
    assert gif_strip.frame_indices(3, 6, 99) == [0, 1, 2]  # a short GIF: every frame once
    assert gif_strip.frame_indices(10, 1, 9) == [9]


def test_the_strip_shows_the_picked_frames_side_by_side(tmp_path):
    # Frame k is a flat grey of value 20·k, so each column of the strip says which frame it is.
    frames = [Image.new("RGB", (8, 6), (20 * k,) * 3) for k in range(10)]
    gif = tmp_path / "episode.gif"
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=50)
    out = tmp_path / "strip.png"
    assert gif_strip.main([str(gif), str(out), "--frames", "3"]) == 0
    picture = Image.open(out).convert("RGB")
    assert picture.size == (3 * 8, 6 + gif_strip.CAPTION_ROWS)
    below_caption = gif_strip.CAPTION_ROWS + 3
    values = [picture.getpixel((column * 8 + 4, below_caption))[0] for column in range(3)]
    assert values == pytest.approx([0, 20 * 4, 20 * 9], abs=8)  # frames 0, 4 (4.5 rounds to 4), 9
