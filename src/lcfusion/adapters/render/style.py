"""What every raster picture shares: the range colour map, one colour per cluster id, text."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from lcfusion.core.types import FloatArray, UInt8Image

__all__ = [
    "BLACK",
    "FONT",
    "PALETTE",
    "RGB",
    "WHITE",
    "cluster_colour",
    "outlined_text",
    "range_colours",
]

#: An RGB colour, 0-255 per channel.
RGB = tuple[int, int, int]

BLACK: RGB = (0, 0, 0)
WHITE: RGB = (255, 255, 255)
FONT = cv2.FONT_HERSHEY_SIMPLEX

#: Colours (RGB) of successive cluster ids; a cluster's spans, box and top-down points share
#: one, so the same object reads the same in every picture of a frame.
PALETTE: tuple[RGB, ...] = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 200, 200),
    (240, 50, 230),
    (128, 128, 0),
)


def cluster_colour(label: int) -> RGB:
    """The palette colour of a cluster id (ids wrap around the palette)."""
    return PALETTE[label % len(PALETTE)]


@lru_cache(maxsize=1)
def _turbo_rgb() -> UInt8Image:
    """OpenCV's 256-entry *turbo* colour map as RGB (building it costs ~20 ms, so it is cached)."""
    bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(-1, 1), cv2.COLORMAP_TURBO)
    lut: UInt8Image = np.ascontiguousarray(bgr.reshape(-1, 3)[:, ::-1])
    lut.setflags(write=False)
    return lut


def range_colours(ranges_m: FloatArray, near_m: float, far_m: float) -> UInt8Image:
    """(N, 3) RGB uint8 colours of ranges on OpenCV's *turbo* map: blue at ``near_m``, red at
    ``far_m`` (metres; ranges outside are clipped to the ends)."""
    span = max(far_m - near_m, 1e-9)
    levels = np.clip((np.asarray(ranges_m, dtype=np.float64) - near_m) / span, 0.0, 1.0)
    result: UInt8Image = _turbo_rgb()[np.round(levels * 255.0).astype(np.intp)]
    return result


def outlined_text(
    canvas: UInt8Image,
    text: str,
    origin_px: tuple[int, int],
    scale: float,
    colour: RGB = WHITE,
    outline: RGB = BLACK,
) -> None:
    """Write ``text`` in place with its baseline starting at ``origin_px``, ringed by
    ``outline`` so it reads on any background."""
    cv2.putText(canvas, text, origin_px, FONT, scale, outline, 3, cv2.LINE_AA)
    cv2.putText(canvas, text, origin_px, FONT, scale, colour, 1, cv2.LINE_AA)
