"""Pictures of a simulated run: the room map, trajectories, state plots, captions, video.

Everything here writes files (PNG through matplotlib's Agg canvas — no global backend, no
window — and MP4 through OpenCV) from plain arrays and core types, so the app layer decides
what to draw and this module only how. Frames: the room map and trajectories are in the
world frame (metres). Annotated camera images and top-down cluster views come from
:mod:`lcfusion.adapters.render`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from lcfusion.adapters.render import range_colours
from lcfusion.adapters.sim.scenario import BoxShape, ObstacleSpec, Scenario
from lcfusion.core.types import (
    FloatArray,
    UInt8Image,
)
from lcfusion.errors import SimulationError

__all__ = [
    "MapMarker",
    "VideoRecorder",
    "draw_caption",
    "draw_room",
    "draw_scan_points",
    "save_pose_plot",
    "save_trajectory_plot",
    "save_velocity_plot",
]


#: A time series: a sequence of floats or an (N,) float64 array.
Series = Sequence[float] | FloatArray


@dataclass(frozen=True)
class MapMarker:
    """A labelled point on the room map (world frame, metres)."""

    x_m: float
    y_m: float
    text: str


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _footprint(solid: ObstacleSpec, box: BoxShape) -> FloatArray:
    """The four floor corners of a box (world frame, metres)."""
    sx, sy, _ = box.size_m
    yaw = math.radians(solid.yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2.0
    rotation = np.array([[c, -s], [s, c]])
    corners: FloatArray = local @ rotation.T + np.asarray(solid.position_m)
    return corners


def _solid_patch(solid: ObstacleSpec, face: str, edge: str) -> Polygon | Circle:
    if isinstance(solid.geometry, BoxShape):
        return Polygon(
            _footprint(solid, solid.geometry), closed=True, facecolor=face, edgecolor=edge
        )
    return Circle(solid.position_m, solid.geometry.radius_m, facecolor=face, edgecolor=edge)


def draw_room(ax: Axes, scenario: Scenario) -> None:
    """Draw the room's walls, obstacles (brown), objects (orange, labelled), start and goal."""
    room = scenario.room
    t = room.wall_thickness_m
    ax.add_patch(
        Rectangle(
            (room.x_min_m - t, room.y_min_m - t),
            room.x_max_m - room.x_min_m + 2 * t,
            room.y_max_m - room.y_min_m + 2 * t,
            facecolor="none",
            edgecolor="0.3",
            linewidth=3,
        )
    )
    for obstacle in scenario.obstacles:
        ax.add_patch(_solid_patch(obstacle, "#c8a06e", "#6b4f2a"))
    for obj in scenario.objects:
        ax.add_patch(_solid_patch(obj, "#ffb347", "#b35900"))
        x, y = obj.position_m
        ax.annotate(
            obj.label,
            (x, y),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            color="#b35900",
        )
    start, goal = scenario.robot.start, scenario.mission.goal
    ax.plot(start.x_m, start.y_m, "o", color="tab:green", markersize=8, label="start")
    ax.add_patch(
        Circle(
            (goal.x_m, goal.y_m),
            goal.position_tolerance_m,
            facecolor="none",
            edgecolor="tab:red",
            linestyle="--",
        )
    )
    ax.plot(goal.x_m, goal.y_m, "*", color="tab:red", markersize=11, label="goal")
    ax.arrow(
        goal.x_m,
        goal.y_m,
        0.4 * math.cos(goal.theta_rad),
        0.4 * math.sin(goal.theta_rad),
        width=0.02,
        color="tab:red",
        length_includes_head=True,
    )
    ax.set_xlim(room.x_min_m - 0.3, room.x_max_m + 0.3)
    ax.set_ylim(room.y_min_m - 0.3, room.y_max_m + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)


def save_trajectory_plot(
    path: Path,
    scenario: Scenario,
    x_m: Series,
    y_m: Series,
    stops: Sequence[MapMarker] = (),
    detections: Sequence[MapMarker] = (),
) -> Path:
    """The robot's path over the room map (thesis Fig. 4.6/4.7).

    ``stops`` mark where the robot stood at each stop; ``detections`` where the detected
    objects were estimated to be (world frame, metres).
    """
    figure = Figure(figsize=(7, 7))
    ax = figure.add_subplot()
    draw_room(ax, scenario)
    ax.plot(x_m, y_m, "-", color="tab:blue", linewidth=1.8, label="path")
    if detections:
        ax.plot(
            [d.x_m for d in detections],
            [d.y_m for d in detections],
            "x",
            color="tab:purple",
            markersize=5,
            alpha=0.6,
            label="detected object (world)",
        )
    for index, stop in enumerate(stops):
        ax.plot(
            stop.x_m,
            stop.y_m,
            "s",
            color="tab:red",
            markersize=8,
            label="robot at stop" if index == 0 else None,
        )
        ax.annotate(
            stop.text,
            (stop.x_m, stop.y_m),
            xytext=(8, -12),
            textcoords="offset points",
            fontsize=8,
            color="tab:red",
        )
    ax.set_title(f"{scenario.name}: trajectory")
    ax.legend(loc="upper left", fontsize=8)
    return _save(figure, path)


def _shade(ax: Axes, intervals: Sequence[tuple[float, float]]) -> None:
    for index, (t0, t1) in enumerate(intervals):
        ax.axvspan(t0, t1, color="tab:red", alpha=0.12, label="stop" if index == 0 else None)


def _save_time_series(
    path: Path,
    figsize: tuple[float, float],
    t_s: Series,
    series: Sequence[tuple[str, Series]],
    color: str,
    stop_intervals: Sequence[tuple[float, float]],
    legend: bool = False,
) -> Path:
    """One panel per (y-label, values) in ``series`` against sim time (s), stops shaded.

    ``legend`` names the shaded stops in the top panel.
    """
    figure = Figure(figsize=figsize)
    axes = figure.subplots(len(series), 1, sharex=True)
    for ax, (name, values) in zip(axes, series, strict=True):
        ax.plot(t_s, values, color=color)
        _shade(ax, stop_intervals)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    if legend:
        axes[0].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("sim time (s)")
    return _save(figure, path)


def save_pose_plot(
    path: Path,
    t_s: Series,
    x_m: Series,
    y_m: Series,
    theta_rad: Series,
    stop_intervals: Sequence[tuple[float, float]] = (),
) -> Path:
    """x, y (m) and θ (degrees) against sim time, stops shaded (thesis Figs. 4.9-4.10)."""
    series = (("x (m)", x_m), ("y (m)", y_m), ("θ (deg)", np.degrees(np.asarray(theta_rad))))
    return _save_time_series(
        path, (8, 6), t_s, series, "tab:blue", stop_intervals, legend=bool(stop_intervals)
    )


def save_velocity_plot(
    path: Path,
    t_s: Series,
    v_mps: Series,
    w_radps: Series,
    stop_intervals: Sequence[tuple[float, float]] = (),
) -> Path:
    """Linear (m/s) and angular (rad/s) velocity commands against sim time (thesis Fig. 4.11)."""
    series = (("v (m/s)", v_mps), ("ω (rad/s)", w_radps))
    return _save_time_series(path, (8, 4.5), t_s, series, "tab:orange", stop_intervals)


def draw_scan_points(
    image: UInt8Image,
    uv_px: FloatArray,
    ranges_m: FloatArray,
    max_range_m: float,
    radius_px: int = 2,
) -> UInt8Image:
    """A copy of an RGB image with projected laser points, coloured by range (turbo map).

    Points are (N, 2) pixels (u right, v down); those outside the image are skipped. Colours
    run from blue (0 m) to red (``max_range_m``) on a fixed scale, so a video does not flicker.
    """
    canvas = np.ascontiguousarray(np.asarray(image, dtype=np.uint8).copy())
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    height, width = canvas.shape[:2]
    inside = np.all(np.isfinite(uv), axis=1)
    inside &= (uv[:, 0] > -0.5) & (uv[:, 0] < width - 0.5)
    inside &= (uv[:, 1] > -0.5) & (uv[:, 1] < height - 0.5)
    colours = range_colours(np.asarray(ranges_m)[inside], 0.0, max_range_m)
    for (u, v), colour in zip(np.round(uv[inside]).astype(int), colours, strict=True):
        cv2.circle(canvas, (int(u), int(v)), radius_px, tuple(int(c) for c in colour), -1)
    return canvas


def draw_caption(image: UInt8Image, text: str) -> UInt8Image:
    """A copy of an RGB image with ``text`` on a black band along its top edge."""
    canvas = np.ascontiguousarray(np.asarray(image, dtype=np.uint8).copy())
    cv2.rectangle(canvas, (0, 0), (canvas.shape[1], 22), (0, 0, 0), -1)
    cv2.putText(
        canvas, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
    )
    return canvas


class VideoRecorder:
    """Writes RGB frames (uint8, H×W×3, one size) to an MP4 file (OpenCV, ``mp4v`` codec).

    Raises:
        SimulationError: OpenCV cannot open a writer for ``path``, or a frame has the wrong
            size.
    """

    def __init__(self, path: Path, fps: float, width_px: int, height_px: int) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._size = (width_px, height_px)
        self._writer = cv2.VideoWriter(
            str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (width_px, height_px)
        )
        if not self._writer.isOpened():
            msg = f"OpenCV cannot write an mp4v video to {path}"
            raise SimulationError(msg)
        self.frames = 0

    def write(self, frame: UInt8Image) -> None:
        """Append one RGB frame."""
        height, width = frame.shape[:2]
        if (width, height) != self._size:
            msg = f"video frames must be {self._size[0]}x{self._size[1]} px, got {width}x{height}"
            raise SimulationError(msg)
        self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        self._writer.release()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
