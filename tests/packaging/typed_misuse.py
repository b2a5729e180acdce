"""Calls that ``mypy --strict`` must reject when lcfusion's types reach it from the wheel."""

from __future__ import annotations

import lcfusion


def misuse() -> str:
    """A range where a scan belongs, and a float returned as a string."""
    points = lcfusion.scan_to_points(1.5)
    camera = lcfusion.load_camera_info("camera.yaml")
    return camera.width + len(points.xy)
