"""Drawing on images: projected scans and other annotations (OpenCV, RGB uint8 in and out)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from lcfusion.core.types import Cluster, Detection, FloatArray, LaserScan, UInt8Image

__all__ = ["annotate_detections", "draw_scan_overlay", "plot_scan_topdown", "range_colours"]


@lru_cache(maxsize=1)
def _turbo_rgb() -> UInt8Image:
    """OpenCV's 256-entry *turbo* colour map as RGB (building it costs ~20 ms, so it is cached)."""
    import cv2

    bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(-1, 1), cv2.COLORMAP_TURBO)
    lut: UInt8Image = np.ascontiguousarray(bgr.reshape(-1, 3)[:, ::-1])
    lut.setflags(write=False)
    return lut


def range_colours(ranges_m: FloatArray, near_m: float, far_m: float) -> UInt8Image:
    """(N, 3) RGB uint8 colours of ranges on OpenCV's *turbo* map: blue near, red far."""
    span = max(far_m - near_m, 1e-9)
    levels = np.clip((np.asarray(ranges_m, dtype=np.float64) - near_m) / span, 0.0, 1.0)
    result: UInt8Image = _turbo_rgb()[np.round(levels * 255.0).astype(np.intp)]
    return result


def draw_scan_overlay(
    image_rgb: UInt8Image,
    uv_px: FloatArray,
    ranges_m: FloatArray,
    radius_px: int = 3,
    legend: bool = True,
) -> UInt8Image:
    """Draw projected laser points on a copy of an RGB image, coloured by range.

    Args:
        image_rgb: H×W×3 uint8 RGB image (not modified).
        uv_px: (N, 2) pixel positions (u right, v down); NaN rows and points outside the image
            are skipped.
        ranges_m: (N,) range of each point, metres (sets its colour: blue near, red far).
        radius_px: dot radius, pixels.
        legend: write the colour scale's near and far ranges in the top-left corner.

    Returns:
        The annotated H×W×3 uint8 RGB image.
    """
    import cv2

    canvas = np.ascontiguousarray(np.asarray(image_rgb, dtype=np.uint8).copy())
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    ranges = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
    height, width = canvas.shape[:2]
    ok = np.all(np.isfinite(uv), axis=1) & np.isfinite(ranges)
    ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] < width - 0.5) & (uv[:, 1] >= -0.5)
    ok &= uv[:, 1] < height - 0.5
    if not ok.any():
        return canvas
    near, far = float(ranges[ok].min()), float(ranges[ok].max())
    colours = range_colours(ranges[ok], near, far)
    for (u, v), colour in zip(np.round(uv[ok]).astype(int), colours, strict=True):
        c = (int(colour[0]), int(colour[1]), int(colour[2]))
        cv2.circle(canvas, (int(u), int(v)), radius_px + 1, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(canvas, (int(u), int(v)), radius_px, c, -1, cv2.LINE_AA)
    if legend:
        bar = range_colours(np.linspace(near, far, 128, dtype=np.float64), near, far)
        x0, y0 = 10, 10
        for i, colour in enumerate(bar):
            c = (int(colour[0]), int(colour[1]), int(colour[2]))
            cv2.line(canvas, (x0 + i, y0), (x0 + i, y0 + 10), c, 1)
        label = f"{near:.2f} m - {far:.2f} m"
        cv2.putText(canvas, label, (x0, y0 + 26), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3)
        cv2.putText(
            canvas, label, (x0, y0 + 26), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1
        )
    return canvas


#: Box colours (RGB) of successive detections.
_PALETTE: tuple[tuple[int, int, int], ...] = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
)


def annotate_detections(
    image_rgb: UInt8Image, detections: Sequence[Detection], show_proposals: bool = True
) -> UInt8Image:
    """Draw detections on a copy of an RGB image, like the thesis' Fig. 3.11 / 4.8.

    Every proposal of a detection is a thin line, the chosen box a thick one; above the
    chosen box: ``label  p=probability  distance m``.

    Args:
        image_rgb: H×W×3 uint8 RGB image (not modified).
        detections: what to draw (boxes in pixels, x1/y1 exclusive).
        show_proposals: also draw the boxes that were not chosen.

    Returns:
        The annotated H×W×3 uint8 RGB image.
    """
    import cv2

    canvas = np.ascontiguousarray(np.asarray(image_rgb, dtype=np.uint8).copy())
    font = cv2.FONT_HERSHEY_SIMPLEX
    for index, detection in enumerate(detections):
        colour = _PALETTE[index % len(_PALETTE)]
        if show_proposals:
            for box in detection.proposals:
                cv2.rectangle(canvas, (box.x0, box.y0), (box.x1 - 1, box.y1 - 1), colour, 1)
        box = detection.box
        cv2.rectangle(canvas, (box.x0, box.y0), (box.x1 - 1, box.y1 - 1), colour, 3)
        text = f"{detection.label}  p={detection.probability:.2f}  {detection.distance_m:.2f} m"
        (text_w, text_h), baseline = cv2.getTextSize(text, font, 0.5, 1)
        top = box.y0 - text_h - baseline - 4
        top = top if top >= 0 else min(box.y0 + 2, canvas.shape[0] - text_h - baseline - 4)
        cv2.rectangle(
            canvas, (box.x0, top), (box.x0 + text_w + 4, top + text_h + baseline + 4), colour, -1
        )
        cv2.putText(
            canvas,
            text,
            (box.x0 + 2, top + text_h + 2),
            font,
            0.5,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    return canvas


def plot_scan_topdown(
    scan: LaserScan,
    clusters: Sequence[Cluster],
    path: str | Path,
    highlight: Sequence[int] = (),
    detections: Sequence[Detection] = (),
    title: str | None = None,
) -> Path:
    """Save a top-down plot of a clustered scan (laser frame, metres), like Fig. 3.5 / 4.12.

    Valid returns that belong to no cluster are small grey dots, each cluster has its own
    colour and id, the clusters whose labels are in ``highlight`` (the ones sent to
    recognition) are drawn large and circled, and each detection's label is written beside
    its cluster. X (forward) points up, Y (left) to the left, as seen from above.

    Returns:
        ``path`` (PNG, parents created).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from lcfusion.core.geometry import scan_to_points

    points = scan_to_points(scan).xyz_m
    figure = Figure(figsize=(6.0, 6.0), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    # Plot (−Y, X): forward up and left to the left, the robot's view from above.
    axes.scatter(-points[:, 1], points[:, 0], s=2, c="0.6", label="scan")
    labelled = {d.cluster.label: d for d in detections}
    chosen = set(highlight)
    for cluster in clusters:
        xy = cluster.points_laser_m
        big = cluster.label in chosen
        artist = axes.scatter(
            -xy[:, 1],
            xy[:, 0],
            s=18 if big else 6,
            zorder=3 if big else 2,
            label=f"cluster {cluster.label} (selected)" if big else "_nolegend_",
        )
        cx, cy = float(cluster.centroid_laser_m[0]), float(cluster.centroid_laser_m[1])
        if big:
            radius = max(cluster.width_m / 2 + 0.1, 0.15)
            axes.add_patch(
                Circle((-cy, cx), radius, fill=False, color=artist.get_facecolor()[0], lw=1.5)
            )
        text = f"{cluster.label}"
        if cluster.label in labelled:
            found = labelled[cluster.label]
            text += f": {found.label} ({found.distance_m:.2f} m)"
        axes.annotate(text, (-cy, cx), xytext=(6, 6), textcoords="offset points", fontsize=8)
    axes.plot([0.0], [0.0], marker="^", color="k", markersize=9, label="laser")
    axes.set_xlabel("−Y (right), m")
    axes.set_ylabel("X (forward), m")
    axes.set_aspect("equal", adjustable="datalim")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best", fontsize=7)
    axes.set_title(title if title is not None else f"scan at t = {scan.stamp_s:.3f} s")
    file = Path(path)
    file.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(file)
    return file
