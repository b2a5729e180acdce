"""A box face with a printed ArUco marker: an object ImageNet has no class for.

The bundled scenario ``aruco_box`` prints :func:`marker_face` (marker 7 of OpenCV's
``DICT_4X4_50`` on cardboard) on the side faces of its object of interest; its texture file
``aruco_box.png`` is this function's output (a test checks they agree).
"""

from __future__ import annotations

import cv2
import numpy as np

from lcfusion.core.types import UInt8Image

__all__ = ["CARDBOARD_RGB", "marker_face"]

#: The colour of a cardboard box, RGB.
CARDBOARD_RGB = (176, 132, 86)


def marker_face(
    marker_id: int, side_px: int = 120, face_rgb: tuple[int, int, int] = CARDBOARD_RGB
) -> UInt8Image:
    """A square box face (RGB, ``side_px``², colour ``face_rgb``) with marker ``marker_id``
    of ``DICT_4X4_50`` printed in its middle: the marker half the side, on a white sheet an
    eighth of the side wider."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    marker = cv2.aruco.generateImageMarker(dictionary, marker_id, side_px // 2)
    face = np.empty((side_px, side_px, 3), dtype=np.uint8)
    face[:] = face_rgb
    margin = side_px // 4 - side_px // 16
    paper = side_px // 2 + 2 * (side_px // 16)
    face[margin : margin + paper, margin : margin + paper] = 245
    start = side_px // 4
    face[start : start + side_px // 2, start : start + side_px // 2] = marker[:, :, None]
    return face
