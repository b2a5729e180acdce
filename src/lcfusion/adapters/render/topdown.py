"""The top-down view of a clustered scan (laser frame, metres), rasterised with OpenCV.

Like the thesis' Figs. 3.5 / 4.12: valid returns are small grey dots, each cluster has its
palette colour (:func:`~lcfusion.adapters.render.style.cluster_colour`, the same as its box on
the camera image) and its id, selected clusters (those sent to recognition) are drawn larger
and circled, and a detection's label and range stand beside its cluster. X (forward) points up
and Y (left) to the left, as seen from above; a metric grid is labelled in metres. One picture
costs a few milliseconds, so ``detect-bag`` draws one per scan.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from lcfusion.adapters.render.style import BLACK, WHITE, cluster_colour, outlined_text
from lcfusion.core.geometry import scan_to_points
from lcfusion.core.types import Cluster, Detection, FloatArray, IntArray, LaserScan, UInt8Image

__all__ = ["draw_topdown"]

_TITLE_BAND_PX = 26
_MARGIN_PX = 12
_GRID_STEPS_M = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
_SCAN_GREY = (150, 150, 150)
_GRID_GREY = (228, 228, 228)
_AXIS_GREY = (190, 190, 190)


@dataclass(frozen=True)
class _View:
    """The metric window shown: forward X in [x_min, x_min + side], lateral Y in
    [y_max - side, y_max] (Y grows to the left), drawn in the square of ``side_px`` whose
    top-left corner is (``left_px``, ``top_px``)."""

    x_min_m: float
    y_max_m: float
    side_m: float
    scale_px_per_m: float
    left_px: float
    top_px: float

    @property
    def side_px(self) -> int:
        """The window's width and height, pixels."""
        return round(self.side_m * self.scale_px_per_m)

    def to_px(self, xy_m: FloatArray) -> IntArray:
        """(N, 2) laser-frame points (X, Y), metres → (N, 2) pixel (u, v)."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        u = self.left_px + (self.y_max_m - xy[:, 1]) * self.scale_px_per_m
        v = self.top_px + (self.x_min_m + self.side_m - xy[:, 0]) * self.scale_px_per_m
        pixels: IntArray = np.round(np.column_stack([u, v])).astype(np.int32)
        return pixels


def _fit_view(xy_m: FloatArray, size_px: int) -> _View:
    """The smallest square around the points and the laser, with a margin of 5 % + 0.3 m."""
    xy = np.vstack([np.asarray(xy_m, dtype=np.float64).reshape(-1, 2), np.zeros((1, 2))])
    low, high = xy.min(axis=0), xy.max(axis=0)
    side = float(max(high - low)) * 1.1 + 0.6
    centre = (low + high) / 2.0
    height_px = size_px - _TITLE_BAND_PX - _MARGIN_PX
    side_px = min(size_px - 2 * _MARGIN_PX, height_px)
    return _View(
        x_min_m=float(centre[0] - side / 2),
        y_max_m=float(centre[1] + side / 2),
        side_m=side,
        scale_px_per_m=side_px / side,
        left_px=(size_px - side_px) / 2,
        top_px=_TITLE_BAND_PX,
    )


def _grid_step(side_m: float) -> float:
    return next((s for s in _GRID_STEPS_M if side_m / s <= 10.0), _GRID_STEPS_M[-1])


def _metres(value: float) -> str:
    return f"{value:g} m"


def _draw_grid(canvas: UInt8Image, view: _View) -> None:
    step = _grid_step(view.side_m)
    left, top = round(view.left_px), round(view.top_px)
    right, bottom = left + view.side_px, top + view.side_px
    first_x = math.ceil(view.x_min_m / step)
    for k in range(first_x, math.floor((view.x_min_m + view.side_m) / step) + 1):
        x = k * step
        v = int(view.to_px(np.array([[x, 0.0]]))[0, 1])
        cv2.line(canvas, (left, v), (right, v), _AXIS_GREY if k == 0 else _GRID_GREY, 1)
        outlined_text(canvas, _metres(round(x, 6)), (left + 2, v - 3), 0.35, BLACK, WHITE)
    y_min = view.y_max_m - view.side_m
    for k in range(math.ceil(y_min / step), math.floor(view.y_max_m / step) + 1):
        y = k * step
        u = int(view.to_px(np.array([[0.0, y]]))[0, 0])
        cv2.line(canvas, (u, top), (u, bottom), _AXIS_GREY if k == 0 else _GRID_GREY, 1)
        outlined_text(canvas, _metres(round(y, 6)), (u + 2, bottom - 4), 0.35, BLACK, WHITE)


def _draw_laser(canvas: UInt8Image, view: _View) -> None:
    """A black triangle at the laser, pointing forward."""
    u, v = (int(c) for c in view.to_px(np.zeros((1, 2)))[0])
    triangle = np.array([[u, v - 9], [u - 6, v + 5], [u + 6, v + 5]], dtype=np.int32)
    cv2.fillPoly(canvas, [triangle], BLACK, cv2.LINE_AA)


def _cluster_text(cluster: Cluster, detection: Detection | None) -> str:
    if detection is None:
        return f"{cluster.label}"
    return f"{cluster.label}: {detection.label} ({detection.distance_m:.2f} m)"


def draw_topdown(
    scan: LaserScan,
    clusters: Sequence[Cluster] = (),
    selected: Sequence[int] = (),
    detections: Sequence[Detection] = (),
    title: str | None = None,
    size_px: int = 600,
) -> UInt8Image:
    """A top-down picture of a clustered scan (see the module docstring), RGB uint8.

    Args:
        scan: the scan; its valid returns (:func:`~lcfusion.core.geometry.scan_to_points`)
            are the grey dots.
        clusters: the scan's clusters (laser frame).
        selected: labels of the clusters to highlight (drawn larger and circled).
        detections: written beside their clusters (``id: label (range m)``).
        title: the text of the top band; ``None`` gives ``scan at t = … s``.
        size_px: width and height of the square picture, pixels.

    Returns:
        A ``size_px`` × ``size_px`` × 3 uint8 RGB image; the window fits the returns, the
        clusters and the laser, X up and Y to the left, at equal scale on both axes.
    """
    canvas = np.full((size_px, size_px, 3), 255, dtype=np.uint8)
    points = scan_to_points(scan).xyz_m[:, :2]
    shown = [points, *(c.points_laser_m[:, :2] for c in clusters)]
    view = _fit_view(np.vstack(shown), size_px)
    _draw_grid(canvas, view)
    px = view.to_px(points)
    inside = np.all((px >= 0) & (px < size_px - 1), axis=1)
    for du in (0, 1):
        for dv in (0, 1):
            canvas[px[inside, 1] + dv, px[inside, 0] + du] = _SCAN_GREY
    found = {d.cluster.label: d for d in detections}
    chosen = set(selected)
    for cluster in clusters:
        colour = cluster_colour(cluster.label)
        big = cluster.label in chosen
        for u, v in view.to_px(cluster.points_laser_m[:, :2]):
            cv2.circle(canvas, (int(u), int(v)), 3 if big else 2, colour, -1, cv2.LINE_AA)
        cu, cv = (int(c) for c in view.to_px(cluster.centroid_laser_m[:2])[0])
        if big:
            radius_m = max(cluster.width_m / 2 + 0.1, 0.15)
            radius_px = max(round(radius_m * view.scale_px_per_m), 6)
            cv2.circle(canvas, (cu, cv), radius_px, colour, 2, cv2.LINE_AA)
        text = _cluster_text(cluster, found.get(cluster.label))
        outlined_text(canvas, text, (cu + 8, cv - 8), 0.45, BLACK, WHITE)
    _draw_laser(canvas, view)
    cv2.rectangle(canvas, (0, 0), (size_px, _TITLE_BAND_PX - 4), (245, 245, 245), -1)
    heading = title if title is not None else f"scan at t = {scan.stamp_s:.3f} s"
    cv2.putText(canvas, heading, (8, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, BLACK, 1, cv2.LINE_AA)
    return canvas
