"""Generated crops of boxes marked with printed ArUco patterns: new classes for fine-tuning.

Each class is one marker id of OpenCV's ``DICT_4X4_50``, printed with a white margin on a
cardboard-brown box face; a crop shows the face under a random perspective, scale, light and
blur in front of a random background — what a robot's box proposals of such a box look like.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from lcfusion.adapters.formats.image import save_image_rgb
from lcfusion.adapters.sim.marker_texture import CARDBOARD_RGB, marker_face
from lcfusion.core.types import UInt8Image

#: Box colours (RGB): cardboard, then painted boxes.
CARDBOARD = CARDBOARD_RGB
PAINTED = ((60, 90, 170), (70, 140, 80), (190, 60, 50), (200, 190, 60))


def marker_crop(
    marker_id: int,
    rng: np.random.Generator,
    size_px: int = 128,
    face_rgb: tuple[int, int, int] = CARDBOARD,
) -> UInt8Image:
    """One view of the marked face, filling 55–90 % of a square crop, before a grey scene."""
    face = marker_face(marker_id, face_rgb=face_rgb)
    # Floors and walls: a grey of any level with a slight tint, and texture noise.
    tint = rng.integers(60, 200) + rng.integers(-15, 16, size=(1, 1, 3))
    background = tint + rng.normal(0, 25, (size_px, size_px, 3))
    crop = np.clip(background, 0, 255).astype(np.uint8)
    side = rng.uniform(0.55, 0.9) * size_px
    centre = size_px / 2 + rng.uniform(-0.1, 0.1, size=2) * size_px
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * side / 2
    corners += rng.normal(0, 0.06 * side, size=(4, 2)) + centre
    source = np.array([[0, 0], [119, 0], [119, 119], [0, 119]], dtype=np.float32)
    matrix = cv2.getPerspectiveTransform(source, corners.astype(np.float32))
    warped = cv2.warpPerspective(face, matrix, (size_px, size_px))
    mask = cv2.warpPerspective(np.full((120, 120), 255, np.uint8), matrix, (size_px, size_px))
    crop[mask > 0] = warped[mask > 0]
    light = rng.uniform(0.6, 1.3)
    out = np.clip(crop.astype(np.float64) * light + rng.normal(0, 6, crop.shape), 0, 255)
    result = out.astype(np.uint8)
    if rng.random() < 0.5:
        result = cv2.GaussianBlur(result, (0, 0), rng.uniform(0.5, 1.5))
    return np.ascontiguousarray(result)


def write_marker_folder(
    root: Path,
    marker_ids: range | list[int],
    per_class: int,
    seed: int = 0,
    painted: bool = False,
) -> Path:
    """``root/marker-<id>/<n>.png``: ``per_class`` views of each marker, all on cardboard
    boxes (the hard case: only the printed pattern differs) or, with ``painted``, each on a
    box of its own colour (:data:`PAINTED`, as different objects differ)."""
    rng = np.random.default_rng(seed)
    for index, marker_id in enumerate(marker_ids):
        colour = PAINTED[index % len(PAINTED)] if painted else CARDBOARD
        for n in range(per_class):
            path = root / f"marker-{marker_id}" / f"{n:03d}.png"
            save_image_rgb(marker_crop(marker_id, rng, face_rgb=colour), path)
    return root
