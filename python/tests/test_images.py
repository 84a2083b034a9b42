"""numpy ↔ Image conversion: round trips, byte layout, and errors that name the field."""

from __future__ import annotations

import numpy as np
import pytest

from skil_bridge.images import (
    DEPTH_F32,
    DEPTH_U16,
    LABEL_U16,
    RGB8,
    ImageError,
    depth_image,
    depth_metres,
    image_array,
    label_image,
    rgb_image,
)
from skil_bridge.proto import types_pb2

RNG = np.random.default_rng(0)


def test_rgb_round_trip_is_row_major_top_row_first() -> None:
    rgb = RNG.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    msg = rgb_image(rgb)
    assert (msg.width, msg.height, msg.format) == (7, 5, RGB8)
    assert msg.data[:3] == bytes(rgb[0, 0])  # top-left pixel first
    assert msg.data[3:6] == bytes(rgb[0, 1])  # then along the row
    np.testing.assert_array_equal(image_array(msg, "rgb", RGB8, 7, 5), rgb)


def test_depth_f32_round_trip_is_little_endian() -> None:
    depth = RNG.uniform(0.1, 3.0, size=(4, 6)).astype(np.float32)
    msg = depth_image(depth)
    assert msg.format == DEPTH_F32
    assert msg.data[:4] == depth[0, 0].astype("<f4").tobytes()
    np.testing.assert_array_equal(image_array(msg, "depth", DEPTH_F32), depth)
    # Big-endian input is converted, not copied byte for byte.
    np.testing.assert_array_equal(image_array(depth_image(depth.astype(">f4"))), depth)


def test_depth_u16_from_metres_rounds_to_mm_and_marks_no_depth() -> None:
    metres = np.array([[0.5, 1.2345, np.nan], [-1.0, 0.0, 70.0]])
    msg = depth_image(metres, DEPTH_U16)
    mm = image_array(msg, "depth", DEPTH_U16)
    np.testing.assert_array_equal(mm, [[500, 1234, 0], [0, 0, 0]])
    back = depth_metres(msg)
    np.testing.assert_allclose(back[0, :2], [0.5, 1.234], rtol=1e-6)
    assert np.isnan(back[0, 2]) and np.all(np.isnan(back[1]))
    # uint16 millimetres pass through unchanged.
    raw = np.array([[1, 65535]], dtype=np.uint16)
    np.testing.assert_array_equal(image_array(depth_image(raw, DEPTH_U16)), raw)


def test_depth_metres_of_f32_marks_invalid_as_nan() -> None:
    msg = depth_image(np.array([[1.5, 0.0, -2.0, np.inf]], dtype=np.float32))
    out = depth_metres(msg)
    assert out[0, 0] == np.float32(1.5) and np.all(np.isnan(out[0, 1:]))


def test_label_round_trip() -> None:
    ids = RNG.integers(0, 40, size=(3, 8)).astype(np.int64)
    msg = label_image(ids)
    assert msg.format == LABEL_U16 and len(msg.data) == 3 * 8 * 2
    np.testing.assert_array_equal(image_array(msg, "seg", LABEL_U16, 8, 3), ids)


@pytest.mark.parametrize(
    ("make", "array", "needle"),
    [
        (rgb_image, np.zeros((4, 4), np.uint8), "cam.rgb: expected an (H, W, 3) RGB array"),
        (rgb_image, np.zeros((4, 4, 4), np.uint8), "cam.rgb: expected an (H, W, 3)"),
        (rgb_image, np.zeros((4, 4, 3), np.float32), "cam.rgb: expected uint8"),
        (rgb_image, np.zeros((0, 4, 3), np.uint8), "cam.rgb"),
        (depth_image, np.zeros((4, 4, 1), np.float32), "cam.rgb: expected a (H, W) depth"),
        (depth_image, np.zeros((4, 4), np.int32), "cam.rgb: expected float depth"),
        (label_image, np.zeros((4, 4), np.float32), "cam.rgb: expected integer segment ids"),
        (label_image, np.full((2, 2), 70000), "cam.rgb: segment ids must lie in 0..65535"),
        (label_image, np.full((2, 2), -1), "cam.rgb: segment ids must lie in 0..65535"),
    ],
)
def test_arrays_of_the_wrong_shape_or_type_are_rejected_naming_the_field(
    make, array: np.ndarray, needle: str
) -> None:
    with pytest.raises(ImageError) as error:
        make(array, field="cam.rgb")
    assert needle in str(error.value)


def test_messages_of_the_wrong_size_are_rejected_naming_the_field() -> None:
    msg = rgb_image(np.zeros((63, 64, 3), np.uint8))
    with pytest.raises(ImageError, match=r"^obs.rgb is 64×63 \(width×height\), expected 64×64$"):
        image_array(msg, "obs.rgb", RGB8, width=64, height=64)
    with pytest.raises(ImageError, match=r"obs\.rgb\.format is PIXEL_FORMAT_RGB8, expected"):
        image_array(msg, "obs.rgb", DEPTH_F32)
    short = types_pb2.Image(width=4, height=4, format=RGB8, data=b"\0" * 47)
    with pytest.raises(ImageError, match=r"obs\.rgb\.data has 47 bytes, a 4×4 .* has 48"):
        image_array(short, "obs.rgb")
    unset = types_pb2.Image(width=1, height=1, data=b"\0")
    with pytest.raises(ImageError, match="PIXEL_FORMAT_UNSPECIFIED, not a pixel format"):
        image_array(unset, "obs.rgb")
    with pytest.raises(ImageError, match="is not a depth format"):
        depth_image(np.zeros((2, 2), np.float32), RGB8)
