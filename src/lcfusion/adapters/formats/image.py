"""Image files: reading them as RGB uint8 arrays, writing and encoding RGB arrays (OpenCV).

lcfusion's images are always RGB, H×W×3, uint8; OpenCV's BGR order is converted here and
nowhere else. Grey images become three equal channels; an alpha channel is dropped; 16-bit
files are scaled to 8 bits by OpenCV; float images (TIFF, HDR, EXR, PFM) are refused rather
than tone-mapped silently.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from lcfusion.adapters.formats.image_header import HEADER_BYTES, check_pixel_limit
from lcfusion.core.types import UInt8Image, rgb_image
from lcfusion.errors import ImageError

__all__ = ["ImageFormat", "bundled_photo", "encode_image_rgb", "load_image_rgb", "save_image_rgb"]

#: The in-memory encodings of :func:`encode_image_rgb`.
ImageFormat = Literal["jpeg", "png"]


#: Magic numbers of the formats that can hold floating-point pixels: TIFF (both byte orders),
#: Radiance HDR, OpenEXR, PFM.
_FLOAT_CAPABLE = (b"II*\0", b"MM\0*", b"#?RADIANCE", b"#?RGBE", b"v/1\x01", b"PF", b"Pf")


def _holds_floats(buffer: NDArray[np.uint8]) -> bool:
    """Whether an image of a float-capable format decodes to floating-point pixels."""
    try:
        native = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return False
    return native is not None and native.dtype.kind == "f"


def load_image_rgb(path: str | Path) -> UInt8Image:
    """Read an image file (PNG, JPEG, …) as an RGB uint8 H×W×3 array.

    The size in the file's header is checked against
    :data:`~lcfusion.adapters.formats.image_header.MAX_IMAGE_PIXELS` before decoding.

    Raises:
        ImageError: the file is missing, claims more pixels than the limit, or is not an
            image OpenCV can decode.
    """
    file = Path(path)
    if not file.is_file():
        raise ImageError(f"image file {file} does not exist")
    try:
        data = file.read_bytes()
    except OSError as err:
        raise ImageError(f"cannot read image file {file}: {err.strerror or err}") from err
    check_pixel_limit(data[:HEADER_BYTES], f"image file {file}")
    buffer = np.frombuffer(data, np.uint8)
    if data.startswith(_FLOAT_CAPABLE) and _holds_floats(buffer):
        raise ImageError(
            f"image file {file} holds floating-point pixels (a float or HDR image has no "
            "fixed brightness scale); convert it to an 8- or 16-bit image first"
        )
    try:
        bgr = cv2.imdecode(buffer, cv2.IMREAD_COLOR) if data else None
    except cv2.error as err:
        raise ImageError(f"cannot decode image file {file}: {err.msg.strip()}") from err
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


def bundled_photo(name: str) -> UInt8Image:
    """scikit-image's bundled picture ``name`` (a ``skimage.data`` function; nothing is
    downloaded) as uint8 RGB, H×W×3: a grey one repeated into three channels, an alpha
    channel dropped, each value cast to uint8 as it is (a boolean picture reads 0 and 1)."""
    from skimage import data

    image = np.asarray(getattr(data, name)())
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    photo: UInt8Image = np.ascontiguousarray(image[:, :, :3], dtype=np.uint8)
    return photo
