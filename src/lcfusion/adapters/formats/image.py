"""Image files: reading them as RGB uint8 arrays, writing and encoding RGB arrays (OpenCV).

lcfusion's images are always RGB, H×W×3, uint8; OpenCV's BGR order is converted here and
nowhere else. Grey images become three equal channels; an alpha channel is dropped; 16-bit
files are scaled to 8 bits by OpenCV.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from lcfusion.core.types import UInt8Image, rgb_image
from lcfusion.errors import ImageError

__all__ = ["ImageFormat", "encode_image_rgb", "load_image_rgb", "save_image_rgb"]

#: The in-memory encodings of :func:`encode_image_rgb`.
ImageFormat = Literal["jpeg", "png"]


def load_image_rgb(path: str | Path) -> UInt8Image:
    """Read an image file (PNG, JPEG, …) as an RGB uint8 H×W×3 array.

    Raises:
        ImageError: the file is missing or is not an image OpenCV can decode.
    """
    file = Path(path)
    if not file.is_file():
        raise ImageError(f"image file {file} does not exist")
    bgr = cv2.imread(str(file), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ImageError(f"cannot decode image file {file} (not an image OpenCV can read)")
    rgb: UInt8Image = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return rgb


def save_image_rgb(image: UInt8Image, path: str | Path) -> Path:
    """Write an RGB uint8 H×W×3 array to ``path`` (format from the suffix; parents created).

    Raises:
        ImageError: the array is not uint8 RGB, or the file cannot be written.
    """
    file = Path(path)
    array = rgb_image(image, f"image file {file}")
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        written = cv2.imwrite(str(file), cv2.cvtColor(array, cv2.COLOR_RGB2BGR))
    except (OSError, cv2.error) as err:
        raise ImageError(f"cannot write image file {file}: {err}") from err
    if not written:
        raise ImageError(f"cannot write image file {file}")
    return file


def encode_image_rgb(image: UInt8Image, fmt: ImageFormat = "jpeg") -> bytes:
    """The bytes of an RGB uint8 H×W×3 array encoded as ``fmt`` (OpenCV's default quality).

    Raises:
        ImageError: the array is not uint8 RGB, or OpenCV cannot encode it.
    """
    array = rgb_image(image, f"an image to encode as {fmt}")
    ok, encoded = cv2.imencode(
        ".jpg" if fmt == "jpeg" else ".png", cv2.cvtColor(array, cv2.COLOR_RGB2BGR)
    )
    if not ok:
        raise ImageError(f"OpenCV could not encode a {array.shape} image as {fmt}")
    return bytes(encoded.tobytes())
