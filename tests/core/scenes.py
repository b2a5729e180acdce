"""Hand-made scans and cameras shared by the core tests."""

from __future__ import annotations

import math

import numpy as np

from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, Transform3D

LMS200_INCREMENT = math.radians(0.5)

#: Laser frame (X fwd, Y left, Z up) → optical frame, camera 0.5 m above the laser.
LASER_TO_OPTICAL = Extrinsic(
    Transform3D(np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), [0.0, 0.5, 0.0])
)
CAMERA = CameraModel.from_intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)


def wall_segment_scan(segments: list[tuple[float, float, float]], n_beams: int = 361) -> LaserScan:
    """An LMS200 scan (−90°…+90°, 0.5°) seeing flat faces perpendicular to X.

    Each segment is (distance_m, bearing_from_deg, bearing_to_deg); beams that hit no segment
    return NaN. Where segments overlap in bearing the nearer one wins.
    """
    bearings = -math.pi / 2 + LMS200_INCREMENT * np.arange(n_beams)
    ranges = np.full(n_beams, np.nan)
    for distance, start, stop in segments:
        hit = (bearings >= math.radians(start) - 1e-9) & (bearings <= math.radians(stop) + 1e-9)
        r = distance / np.cos(bearings)
        ranges = np.where(hit & ~(ranges < r), r, ranges)
    return LaserScan(0.0, "laser", -math.pi / 2, LMS200_INCREMENT, 0.02, 30.0, ranges)
