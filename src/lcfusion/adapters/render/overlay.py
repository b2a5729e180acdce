"""Drawing on camera images: the projected scan, detections and a caption (RGB uint8 in and out).

Every function returns an annotated copy and leaves its input untouched. Pixels: u right,
v down, pixel centres at integers; boxes have exclusive ``x1``/``y1`` (as
:class:`~lcfusion.core.types.BoxProposal`).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from lcfusion.adapters.render.style import (
    BLACK,
    FONT,
    RGB,
    WHITE,
    cluster_colour,
    outlined_text,
    range_colours,
)
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Detection,
    Extrinsic,
    FloatArray,
    LaserScan,
    UInt8Image,
)

__all__ = [
    "CAPTION_HEIGHT_PX",
    "annotate_detections",
    "draw_caption",
    "draw_projected_scan",
    "draw_scan_overlay",
    "project_scan",
]

#: Height of the caption band along an image's top edge, pixels.
CAPTION_HEIGHT_PX = 22


def _canvas(image_rgb: UInt8Image) -> UInt8Image:
    canvas: UInt8Image = np.ascontiguousarray(np.asarray(image_rgb, dtype=np.uint8).copy())
    return canvas


def project_scan(
    scan: LaserScan, camera: CameraModel, extrinsic: Extrinsic
) -> tuple[FloatArray, FloatArray]:
    """Pixels (N, 2) and ranges (N,), metres, of the scan's valid returns that land in the image.

    The scan goes through :func:`~lcfusion.core.geometry.scan_to_points`, the extrinsic and
    :func:`~lcfusion.core.geometry.project_points` in the extrinsic's own convention.
    """
    points = scan_to_points(scan)
    projection = project_points(
        laser_to_camera(points.xyz_m, extrinsic), camera, extrinsic.convention
    )
    visible = projection.in_image
    return projection.uv_px[visible], points.ranges_m[visible]


def draw_scan_overlay(
    image_rgb: UInt8Image,
    uv_px: FloatArray,
    ranges_m: FloatArray,
    scale_m: tuple[float, float] | None = None,
    radius_px: int = 3,
    legend: bool = True,
) -> UInt8Image:
    """Draw projected laser points on a copy of an RGB image, coloured by range (turbo map).

    Args:
        image_rgb: H×W×3 uint8 RGB image (not modified).
        uv_px: (N, 2) pixel positions; non-finite rows and points outside the image are
            skipped.
        ranges_m: (N,) range of each point, metres.
        scale_m: ``(near, far)``, metres: a fixed colour scale, blue at ``near`` and red at
            ``far`` (a video keeps one, so that its colours do not flicker); ``None`` spans
            the drawn points' nearest to farthest range.
        radius_px: dot radius, pixels (each dot has a one-pixel black rim).
        legend: draw the colour bar and its near/far ranges in the bottom-left corner.

    Returns:
        The annotated H×W×3 uint8 RGB image.
    """
    canvas = _canvas(image_rgb)
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    ranges = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
    height, width = canvas.shape[:2]
    ok = np.all(np.isfinite(uv), axis=1) & np.isfinite(ranges)
    ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] < width - 0.5)
    ok &= (uv[:, 1] >= -0.5) & (uv[:, 1] < height - 0.5)
    if scale_m is None:
        if not ok.any():
            return canvas
        scale_m = (float(ranges[ok].min()), float(ranges[ok].max()))
    near_m, far_m = scale_m
    colours = range_colours(ranges[ok], near_m, far_m)
    for (u, v), colour in zip(np.round(uv[ok]).astype(int), colours, strict=True):
        centre = (int(u), int(v))
        cv2.circle(canvas, centre, radius_px + 1, BLACK, -1, cv2.LINE_AA)
        cv2.circle(canvas, centre, radius_px, tuple(int(c) for c in colour), -1, cv2.LINE_AA)
    if legend:
        _draw_legend(canvas, near_m, far_m)
    return canvas


def _draw_legend(canvas: UInt8Image, near_m: float, far_m: float) -> None:
    x0, y0 = 10, canvas.shape[0] - 36
    bar = range_colours(np.linspace(near_m, far_m, 128, dtype=np.float64), near_m, far_m)
    cv2.rectangle(canvas, (x0 - 1, y0 - 1), (x0 + bar.shape[0], y0 + 10), BLACK, 1)
    canvas[y0 : y0 + 10, x0 : x0 + bar.shape[0]] = bar[None, :, :]
    outlined_text(canvas, f"{near_m:.2f} m - {far_m:.2f} m", (x0, y0 + 26), 0.45)


def draw_projected_scan(
    image_rgb: UInt8Image,
    scan: LaserScan,
    camera: CameraModel,
    extrinsic: Extrinsic,
    scale_m: tuple[float, float] | None = None,
    radius_px: int = 3,
    legend: bool = True,
) -> UInt8Image:
    """:func:`project_scan` then :func:`draw_scan_overlay`: the scan drawn on its image."""
    uv, ranges = project_scan(scan, camera, extrinsic)
    return draw_scan_overlay(image_rgb, uv, ranges, scale_m, radius_px, legend)


def _rectangle(canvas: UInt8Image, box: BoxProposal, colour: RGB, thickness: int) -> None:
    cv2.rectangle(canvas, (box.x0, box.y0), (box.x1 - 1, box.y1 - 1), colour, thickness)


def _draw_tag(canvas: UInt8Image, box: BoxProposal, text: str, colour: RGB) -> None:
    """``text`` in white on a band of ``colour`` above the box (inside it at the top edge),
    moved left where it would run off the image."""
    (text_w, text_h), baseline = cv2.getTextSize(text, FONT, 0.5, 1)
    band_h = text_h + baseline + 4
    top = box.y0 - band_h
    top = top if top >= 0 else min(box.y0 + 2, canvas.shape[0] - band_h)
    left = max(min(box.x0, canvas.shape[1] - text_w - 4), 0)
    cv2.rectangle(canvas, (left, top), (left + text_w + 4, top + band_h), colour, -1)
    cv2.putText(canvas, text, (left + 2, top + text_h + 2), FONT, 0.5, WHITE, 1, cv2.LINE_AA)


def annotate_detections(
    image_rgb: UInt8Image,
    detections: Sequence[Detection],
    clusters: Sequence[Cluster] = (),
    show_proposals: bool = True,
) -> UInt8Image:
    """Draw detections on a copy of an RGB image, like the thesis' Fig. 3.11 / 4.8.

    Each detection takes its cluster's palette colour: every proposal a thin (1 px) box, the
    chosen box a thick (3 px) one, and above it ``label  p=probability  distance m``.
    Each of ``clusters`` with a pixel span is a 2 px line across its span at its median row
    (the image's middle row without one).

    Args:
        image_rgb: H×W×3 uint8 RGB image (not modified).
        detections: the detections to draw.
        clusters: clusters whose pixel spans to draw (e.g. every cluster of the frame).
        show_proposals: also draw the boxes that were not chosen.

    Returns:
        The annotated H×W×3 uint8 RGB image.
    """
    canvas = _canvas(image_rgb)
    for cluster in clusters:
        if cluster.pixel_span_u is None:
            continue
        u0, u1 = (round(u) for u in cluster.pixel_span_u)
        v = round(cluster.pixel_v) if cluster.pixel_v is not None else canvas.shape[0] // 2
        cv2.line(canvas, (u0, v), (u1, v), cluster_colour(cluster.label), 2)
    for detection in detections:
        colour = cluster_colour(detection.cluster.label)
        if show_proposals:
            for box in detection.proposals:
                _rectangle(canvas, box, colour, 1)
        _rectangle(canvas, detection.box, colour, 3)
        text = f"{detection.label}  p={detection.probability:.2f}  {detection.distance_m:.2f} m"
        _draw_tag(canvas, detection.box, text, colour)
    return canvas


def draw_caption(image_rgb: UInt8Image, text: str) -> UInt8Image:
    """A copy of an RGB image with ``text`` in white on a black band along its top edge."""
    canvas = _canvas(image_rgb)
    cv2.rectangle(canvas, (0, 0), (canvas.shape[1], CAPTION_HEIGHT_PX), BLACK, -1)
    cv2.putText(canvas, text, (6, 16), FONT, 0.5, WHITE, 1, cv2.LINE_AA)
    return canvas
