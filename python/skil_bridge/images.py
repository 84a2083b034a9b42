"""numpy arrays to and from ``skil.v1.Image`` messages, with shape, dtype and size checks.

Layouts (the protocol's): row-major, top row first, channels interleaved, little-endian.

=====================================  ==========================  =========================
format                                 array                       bytes per pixel
=====================================  ==========================  =========================
``PIXEL_FORMAT_RGB8``                  ``(H, W, 3)`` uint8         3
``PIXEL_FORMAT_DEPTH_F32_METRES``      ``(H, W)`` float32, metres  4
``PIXEL_FORMAT_DEPTH_U16_MILLIMETRES`` ``(H, W)`` uint16, mm       2
``PIXEL_FORMAT_LABEL_U16``             ``(H, W)`` uint16 ids       2
=====================================  ==========================  =========================

Every error is an ``ImageError`` (a ``ValueError``) whose message starts with the field name.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from skil_bridge.proto import types_pb2

RGB8 = types_pb2.PIXEL_FORMAT_RGB8
DEPTH_F32 = types_pb2.PIXEL_FORMAT_DEPTH_F32_METRES
DEPTH_U16 = types_pb2.PIXEL_FORMAT_DEPTH_U16_MILLIMETRES
LABEL_U16 = types_pb2.PIXEL_FORMAT_LABEL_U16

#: Bytes per pixel of each format.
BYTES_PER_PIXEL = {RGB8: 3, DEPTH_F32: 4, DEPTH_U16: 2, LABEL_U16: 2}
_DTYPES = {RGB8: np.dtype("u1"), DEPTH_F32: np.dtype("<f4"), DEPTH_U16: np.dtype("<u2")}
_DTYPES[LABEL_U16] = np.dtype("<u2")


class ImageError(ValueError):
    """An image array or message does not have the shape, type or size it must have."""


def format_name(pixel_format: int) -> str:
    """The enum name of a pixel format (or the number, when it is not one)."""
    try:
        return types_pb2.PixelFormat.Name(pixel_format)
    except ValueError:
        return str(pixel_format)


def _image(array: np.ndarray, pixel_format: int) -> types_pb2.Image:
    height, width = array.shape[:2]
    data = np.ascontiguousarray(array, dtype=_DTYPES[pixel_format]).tobytes()
    return types_pb2.Image(width=width, height=height, format=pixel_format, data=data)


def _check_2d(array: np.ndarray, field: str, what: str) -> None:
    if array.ndim != 2 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ImageError(f"{field}: expected a (H, W) {what} array, got shape {array.shape}")


def rgb_image(array: npt.ArrayLike, field: str = "rgb") -> types_pb2.Image:
    """A ``PIXEL_FORMAT_RGB8`` image from an ``(H, W, 3)`` uint8 array."""
    a = np.asarray(array)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ImageError(f"{field}: expected an (H, W, 3) RGB array, got shape {a.shape}")
    if a.dtype != np.uint8:
        raise ImageError(f"{field}: expected uint8 RGB values (0–255), got dtype {a.dtype}")
    return _image(a, RGB8)


def depth_image(
    array: npt.ArrayLike, pixel_format: int = DEPTH_F32, field: str = "depth"
) -> types_pb2.Image:
    """A depth image from an ``(H, W)`` array of distances along the optical axis.

    ``PIXEL_FORMAT_DEPTH_F32_METRES`` takes floating-point metres (0, negative and non-finite
    values mean "no depth"). ``PIXEL_FORMAT_DEPTH_U16_MILLIMETRES`` takes either uint16
    millimetres as they are, or floating-point metres, rounded to millimetres, with "no depth"
    and anything beyond 65.535 m written as 0.
    """
    a = np.asarray(array)
    _check_2d(a, field, "depth")
    if pixel_format == DEPTH_F32:
        if not np.issubdtype(a.dtype, np.floating):
            raise ImageError(f"{field}: expected float depth in metres, got dtype {a.dtype}")
        return _image(a, DEPTH_F32)
    if pixel_format == DEPTH_U16:
        if a.dtype == np.uint16:
            return _image(a, DEPTH_U16)
        if not np.issubdtype(a.dtype, np.floating):
            raise ImageError(
                f"{field}: expected uint16 millimetres or float metres, got dtype {a.dtype}"
            )
        with np.errstate(invalid="ignore"):
            mm = np.rint(a.astype(np.float64) * 1000.0)
            valid = np.isfinite(mm) & (mm > 0) & (mm <= 65535)
        return _image(np.where(valid, mm, 0).astype(np.uint16), DEPTH_U16)
    raise ImageError(f"{field}: {format_name(pixel_format)} is not a depth format")


def label_image(array: npt.ArrayLike, field: str = "segmentation") -> types_pb2.Image:
    """A ``PIXEL_FORMAT_LABEL_U16`` image from an ``(H, W)`` integer array of segment ids."""
    a = np.asarray(array)
    _check_2d(a, field, "segment id")
    if not np.issubdtype(a.dtype, np.integer):
        raise ImageError(f"{field}: expected integer segment ids, got dtype {a.dtype}")
    if a.dtype != np.uint16 and a.size and (a.min() < 0 or a.max() > 0xFFFF):
        raise ImageError(f"{field}: segment ids must lie in 0..65535, got {a.min()}..{a.max()}")
    return _image(a, LABEL_U16)


def image_array(
    image: types_pb2.Image,
    field: str = "image",
    pixel_format: int | None = None,
    width: int | None = None,
    height: int | None = None,
) -> np.ndarray:
    """The pixels of an ``Image`` message as a read-only numpy array (layouts: module docstring).

    Checks that the format is set (and is ``pixel_format`` when given), that the size is
    ``width`` × ``height`` when given, and that ``data`` holds exactly width × height pixels.
    """
    fmt = image.format
    if fmt not in BYTES_PER_PIXEL:
        raise ImageError(f"{field}.format is {format_name(fmt)}, not a pixel format")
    if pixel_format is not None and fmt != pixel_format:
        raise ImageError(
            f"{field}.format is {format_name(fmt)}, expected {format_name(pixel_format)}"
        )
    if (width is not None and image.width != width) or (
        height is not None and image.height != height
    ):
        raise ImageError(
            f"{field} is {image.width}×{image.height} (width×height), expected "
            f"{width if width is not None else image.width}×"
            f"{height if height is not None else image.height}"
        )
    if image.width == 0 or image.height == 0:
        raise ImageError(f"{field} is {image.width}×{image.height}: an image has pixels")
    expected = image.width * image.height * BYTES_PER_PIXEL[fmt]
    if len(image.data) != expected:
        raise ImageError(
            f"{field}.data has {len(image.data)} bytes, a {image.width}×{image.height} "
            f"{format_name(fmt)} image has {expected}"
        )
    a = np.frombuffer(image.data, dtype=_DTYPES[fmt])
    shape = (image.height, image.width, 3) if fmt == RGB8 else (image.height, image.width)
    return a.reshape(shape)


def depth_metres(image: types_pb2.Image, field: str = "depth") -> np.ndarray:
    """Depth in metres (float32, ``(H, W)``) of either depth format; "no depth" becomes NaN."""
    if image.format == DEPTH_U16:
        mm = image_array(image, field, DEPTH_U16)
        return np.where(mm == 0, np.nan, mm.astype(np.float32) / 1000.0).astype(np.float32)
    metres = image_array(image, field, DEPTH_F32).astype(np.float32)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(metres) & (metres > 0), metres, np.nan).astype(np.float32)
