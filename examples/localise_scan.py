"""Localise objects in a generated LMS200 scan and propose boxes for them, with no model.

Run: ``python examples/localise_scan.py``. It builds a 361-beam scan (180°, 0.5°) that sees
two boxes and a wall, clusters it, prints every cluster, and proposes three boxes for the
closest one in a 640×480 camera mounted 0.5 m above the laser.
"""

from __future__ import annotations

import math

import numpy as np

from lcfusion import CameraModel, Extrinsic, LaserScan, Transform3D
from lcfusion.core.clustering import localise, select_clusters
from lcfusion.core.proposals import propose_boxes


def make_scan() -> LaserScan:
    """Two boxes (1.8 m and 3.2 m ahead) in front of a wall 6 m away, with a little noise."""
    bearings = -math.pi / 2 + math.radians(0.5) * np.arange(361)
    ranges = 6.0 / np.clip(np.cos(bearings), 0.2, None)
    for distance, lo, hi in ((1.8, -6.0, 4.0), (3.2, 15.0, 22.0)):
        hit = (bearings >= math.radians(lo)) & (bearings <= math.radians(hi))
        ranges = np.where(hit, distance / np.cos(bearings), ranges)
    ranges += np.random.default_rng(0).normal(0.0, 0.005, ranges.size)
    return LaserScan(0.0, "laser", -math.pi / 2, math.radians(0.5), 0.02, 8.0, ranges)


def main() -> None:
    camera = CameraModel.from_intrinsics(525.0, 525.0, 320.0, 240.0, 640, 480)
    # Laser (X fwd, Y left, Z up) → camera optical frame (Z fwd, X right, Y down), 0.5 m above.
    laser_to_optical = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    extrinsic = Extrinsic(Transform3D(laser_to_optical, [0.0, 0.5, 0.0]))
    clusters = localise(make_scan(), extrinsic, camera)
    for cluster in clusters:
        span = cluster.pixel_span_u
        pixels = "out of view" if span is None else f"{span[0]:.0f}-{span[1]:.0f}"
        print(
            f"cluster {cluster.label}: {cluster.n_points:3d} points,"
            f" nearest {cluster.nearest_m:.2f} m,"
            f" bearing {math.degrees(cluster.bearing_rad):+6.1f} deg,"
            f" width {cluster.width_m:.2f} m, pixels {pixels}"
        )
    (closest,) = select_clusters(clusters, "closest")
    for box in propose_boxes(closest, camera, extrinsic):
        print(f"box {box.index}: {box.as_xyxy()}")


if __name__ == "__main__":
    main()
