"""An encoded image's size from its header, read before anything is decoded.

A few bytes of a PNG, JPEG, BMP, GIF or WebP file say how many pixels it decodes to; a
1 MB PNG can claim 20000×20000 (1.2 GB decoded). :func:`encoded_image_size` reads that
size without decoding, so callers refuse an image above :data:`MAX_IMAGE_PIXELS`
(:func:`check_pixel_limit`) or one whose size disagrees with the camera's before paying for
it. Other formats (TIFF, …) give ``None`` and are left to OpenCV's own limit.
"""

from __future__ import annotations

import struct

from lcfusion.errors import ImageError

__all__ = ["HEADER_BYTES", "MAX_IMAGE_PIXELS", "check_pixel_limit", "encoded_image_size"]

#: How much of an encoded image's start to read for its size (a JPEG's Exif segment, up to
#: 64 KiB, comes before its frame header).
HEADER_BYTES = 1 << 18

#: The most pixels an image may have: 40 MP, above 8K UHD (7680×4320, 33.2 MP); 120 MB as
#: RGB uint8.
MAX_IMAGE_PIXELS = 40_000_000

_PNG = b"\x89PNG\r\n\x1a\n"
#: JPEG start-of-frame markers (they carry the size); C4, C8 and CC are not frames.
_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
#: JPEG markers without a length field.
_STANDALONE = frozenset([0x01, *range(0xD0, 0xDA)])


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in _STANDALONE:
            i += 2
            continue
        if marker in _SOF:
            if i + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[i + 5 : i + 9])
            return int(width), int(height)
        (length,) = struct.unpack(">H", data[i + 2 : i + 4])
        i += 2 + int(length)
    return None


def _webp_size(data: bytes) -> tuple[int, int] | None:
    chunk = data[12:16]
    if chunk == b"VP8X" and len(data) >= 30:
        width = 1 + int.from_bytes(data[24:27], "little")
        height = 1 + int.from_bytes(data[27:30], "little")
        return width, height
    if chunk == b"VP8 " and len(data) >= 30:
        width, height = struct.unpack("<HH", data[26:30])
        return int(width) & 0x3FFF, int(height) & 0x3FFF
    if chunk == b"VP8L" and len(data) >= 25:
        bits = int.from_bytes(data[21:25], "little")
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    return None


def encoded_image_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` in pixels from an encoded image's header, or ``None`` when the
    format is not one read here (or the header is cut short)."""
    if data.startswith(_PNG) and len(data) >= 24 and data[12:16] == b"IHDR":
        width, height = struct.unpack(">II", data[16:24])
        return int(width), int(height)
    if data.startswith(b"\xff\xd8"):
        return _jpeg_size(data)
    if data.startswith(b"BM") and len(data) >= 26:
        width, height = struct.unpack("<ii", data[18:26])
        return abs(int(width)), abs(int(height))
    if data[:6] in (b"GIF87a", b"GIF89a") and len(data) >= 10:
        width, height = struct.unpack("<HH", data[6:10])
        return int(width), int(height)
    if data.startswith(b"RIFF") and data[8:12] == b"WEBP":
        return _webp_size(data)
    return None


def check_pixel_limit(data: bytes, source: str) -> tuple[int, int] | None:
    """The header's size of ``data`` (see :func:`encoded_image_size`), checked.

    Raises:
        ImageError: the header claims more than :data:`MAX_IMAGE_PIXELS` pixels (naming
            ``source`` and the size).
    """
    size = encoded_image_size(data)
    if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
        raise ImageError(
            f"{source} is {size[0]}x{size[1]} pixels by its header, more than lcfusion's "
            f"limit of {MAX_IMAGE_PIXELS // 1_000_000} MP; not decoded"
        )
    return size
