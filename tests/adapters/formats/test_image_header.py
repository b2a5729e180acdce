"""An image's size is read from its header, and an image over the pixel limit is never decoded."""

from __future__ import annotations

import io
import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image
from tests.bag_scenes import CAMERA, EXTRINSIC, scene_scan

from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.formats.image_header import (
    MAX_IMAGE_PIXELS,
    check_pixel_limit,
    encoded_image_size,
)
from lcfusion.adapters.rosbag import BagWriter
from lcfusion.app.bag_run import BagRunOptions
from lcfusion.app.bootstrap import detect_bag
from lcfusion.errors import BagError, ImageError

_PICTURE = np.random.default_rng(0).integers(0, 255, (37, 53, 3), dtype=np.uint8)


def _cv2(ext: str) -> bytes:
    ok, data = cv2.imencode(ext, _PICTURE)
    assert ok
    return bytes(data)


def _pil(fmt: str, **options: object) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(_PICTURE).save(buffer, format=fmt, **options)
    return buffer.getvalue()


def _png_claiming(width: int, height: int) -> bytes:
    """A valid PNG (CRCs right) whose header says ``width``×``height``, with a tiny body."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(b"\0" * 64))
        + chunk(b"IEND", b"")
    )


def _jpeg_with_exif_first(size: int) -> bytes:
    """A JPEG with an APP1 segment of ``size`` bytes before its frame header."""
    data = _cv2(".jpg")
    app1 = b"\xff\xe1" + struct.pack(">H", size + 2) + b"Exif\0\0" + b"\0" * (size - 6)
    return data[:2] + app1 + data[2:]


@pytest.mark.parametrize(
    "data",
    [
        _cv2(".png"),
        _cv2(".jpg"),
        _cv2(".bmp"),
        _cv2(".webp"),
        _pil("WEBP", lossless=True),
        _pil("WEBP", exif=b"Exif\0\0" + b"\0" * 40),  # the extended (VP8X) layout
        _pil("GIF"),
        _pil("JPEG", progressive=True),
        _jpeg_with_exif_first(60_000),
    ],
    ids=[
        "png",
        "jpeg",
        "bmp",
        "webp",
        "webp-lossless",
        "webp-extended",
        "gif",
        "jpeg-prog",
        "jpeg-exif",
    ],
)
def test_the_header_gives_the_decoded_size(data: bytes) -> None:
    assert encoded_image_size(data) == (53, 37)


def test_formats_it_does_not_read_and_cut_headers_give_no_size() -> None:
    assert encoded_image_size(_pil("TIFF")) is None
    assert encoded_image_size(_cv2(".png")[:20]) is None
    assert encoded_image_size(_cv2(".jpg")[:100]) is None
    assert encoded_image_size(b"") is None


def test_an_image_file_claiming_more_than_the_limit_is_refused_before_decoding(
    tmp_path: Path,
) -> None:
    path = tmp_path / "huge.png"
    path.write_bytes(_png_claiming(100_000, 100_000))
    with pytest.raises(ImageError, match=r"huge\.png is 100000x100000 pixels by its header"):
        load_image_rgb(path)
    limit = tmp_path / "limit.png"
    side = int(MAX_IMAGE_PIXELS**0.5) + 1
    limit.write_bytes(_png_claiming(side, side))
    with pytest.raises(ImageError, match="more than lcfusion's limit of 40 MP; not decoded"):
        load_image_rgb(limit)
    assert check_pixel_limit(_png_claiming(7680, 4320), "8K") == (7680, 4320)


def test_an_image_that_does_not_decode_is_an_image_error(tmp_path: Path) -> None:
    path = tmp_path / "lying.png"
    path.write_bytes(_png_claiming(3000, 2000))  # the body holds far fewer pixels
    with pytest.raises(ImageError, match=r"cannot decode image file .*lying\.png"):
        load_image_rgb(path)


def test_a_bag_image_of_another_size_than_the_camera_is_not_decoded(tmp_path: Path) -> None:
    bag = tmp_path / "claims.bag"
    with BagWriter(bag) as writer:
        writer.write_transforms([EXTRINSIC.laser_to_camera.inverse()], 10.0, static=True)
        writer.write_camera_info(CAMERA, 10.0)
        for k, payload in enumerate([_png_claiming(20_000, 20_000), _png_claiming(90_000, 90_000)]):
            writer.write_scan(scene_scan(10.0 + 0.1 * k))
            writer.write_compressed_image(payload, 10.01 + 0.1 * k, fmt="png")
    with pytest.raises(BagError, match="not one frame"):  # and neither was decoded
        detect_bag(bag, BagRunOptions(out_dir=tmp_path / "out"))
    kinds = [json.loads(line)["kind"] for line in (tmp_path / "out" / "warnings.jsonl").open()]
    assert kinds == ["image_size_mismatch", "image_size_mismatch"]  # not bad_image: no decoding
    text = (tmp_path / "out" / "warnings.jsonl").read_text()
    assert "image is 20000x20000 but camera_info says 320x240" in text
