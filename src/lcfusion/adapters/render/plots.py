"""Navigation figures as PNG files: the map with paths, x/y/θ over time, v/ω over time.

They follow the reference thesis' Figs. 4.6-4.11 and serve every world through the neutral
:class:`~lcfusion.core.world_map.WorldMap` (the simulators convert theirs:
:mod:`lcfusion.adapters.sim.maps`). matplotlib draws on its Agg canvas: no global backend is
set and no window opens, so a live window (:mod:`~lcfusion.adapters.render.live_view`) may run
beside. World frame, metres, radians (θ is plotted in degrees), seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from lcfusion.core.navigation.trajectory import TrajectorySample, trajectory_arrays
from lcfusion.core.types import FloatArray, Pose2D
from lcfusion.core.world_map import MapMarker, WorldMap

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "StopLike",
    "plot_map",
    "plot_mission",
    "plot_pose",
    "plot_success_by_difficulty",
    "plot_velocity",
]

_OBSTACLE = {"facecolor": "#c8a06e", "edgecolor": "#6b4f2a"}
_OBJECT = {"facecolor": "#ffb347", "edgecolor": "#b35900"}
_PATH_COLOURS = ("tab:blue", "tab:purple", "tab:cyan", "tab:olive")


class StopLike(Protocol):
    """A stop of a mission, as the figures need it (``app.mission.StopRecord`` is one)."""

    @property
    def label(self) -> str:
        """What the robot stopped for."""
        ...

    @property
    def t_start(self) -> float:
        """When the stop began, seconds."""
        ...

    @property
    def t_end(self) -> float:
        """When the robot moved on, seconds."""
        ...

    @property
    def pose(self) -> Pose2D | None:
        """Where the robot stood, or ``None`` without odometry."""
        ...


def _new_figure(width_in: float, height_in: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _draw_world(ax: Axes, world: WorldMap) -> None:
    from matplotlib.patches import Circle, Polygon

    for x0, y0, x1, y1 in world.segments_m:
        ax.plot([x0, x1], [y0, y1], color="0.3", linewidth=2.5, solid_capstyle="projecting")
    for x, y, r in world.circles_m:
        ax.add_patch(Circle((x, y), r, **_OBSTACLE))
    for corners in world.polygons_m:
        ax.add_patch(Polygon(corners, closed=True, **_OBSTACLE))
    for obj in world.objects:
        if obj.corners_m is not None:
            ax.add_patch(Polygon(obj.corners_m, closed=True, **_OBJECT))
        elif obj.radius_m is not None:
            ax.add_patch(Circle((obj.x_m, obj.y_m), obj.radius_m, **_OBJECT))
        ax.annotate(
            obj.label,
            (obj.x_m, obj.y_m),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            color=_OBJECT["edgecolor"],
        )


def _draw_pose(ax: Axes, pose: Pose2D, marker: str, colour: str, label: str) -> None:
    ax.plot(pose.x_m, pose.y_m, marker, color=colour, markersize=9, label=label)
    ax.arrow(
        pose.x_m,
        pose.y_m,
        0.4 * math.cos(pose.theta_rad),
        0.4 * math.sin(pose.theta_rad),
        width=0.02,
        color=colour,
        length_includes_head=True,
    )


def _draw_markers(ax: Axes, stops: Sequence[MapMarker], detections: Sequence[MapMarker]) -> None:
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
        label = "robot at stop" if index == 0 else None
        ax.plot(stop.x_m, stop.y_m, "s", color="tab:red", markersize=8, label=label)
        if stop.text:
            ax.annotate(
                stop.text,
                (stop.x_m, stop.y_m),
                xytext=(8, -12),
                textcoords="offset points",
                fontsize=8,
                color="tab:red",
            )


def plot_map(
    path: Path,
    world: WorldMap,
    trajectories: Mapping[str, Sequence[TrajectorySample]],
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    goal_tolerance_m: float | None = None,
    stops: Sequence[MapMarker] = (),
    detections: Sequence[MapMarker] = (),
    robot_radius_m: float | None = None,
    title: str = "",
) -> Path:
    """The map with named paths over it (thesis Figs. 4.6/4.7); returns ``path`` (PNG).

    Args:
        path: the PNG to write (parents created).
        world: walls, obstacles and labelled objects.
        trajectories: paths by legend name (empty ones are skipped).
        start / goal: poses drawn with their heading; ``goal_tolerance_m`` adds a dashed
            circle of that radius around the goal.
        stops: where the robot stood at each stop (red squares, with their text).
        detections: where detected objects were estimated to be (purple crosses).
        robot_radius_m: draw the robot's disc at the end of each path.
        title: the figure's title.
    """
    from matplotlib.patches import Circle

    figure = _new_figure(7, 7)
    ax = figure.add_subplot()
    _draw_world(ax, world)
    for index, (name, samples) in enumerate(trajectories.items()):
        if not samples:
            continue
        columns = trajectory_arrays(samples)
        colour = _PATH_COLOURS[index % len(_PATH_COLOURS)]
        ax.plot(columns["x_m"], columns["y_m"], "-", color=colour, linewidth=1.8, label=name)
        if robot_radius_m is not None:
            last = samples[-1]
            ax.add_patch(Circle((last.x_m, last.y_m), robot_radius_m, fill=False, color=colour))
    if start is not None:
        _draw_pose(ax, start, "o", "tab:green", "start")
    if goal is not None:
        _draw_pose(ax, goal, "*", "tab:red", "goal")
        if goal_tolerance_m is not None:
            ax.add_patch(
                Circle(
                    (goal.x_m, goal.y_m),
                    goal_tolerance_m,
                    facecolor="none",
                    edgecolor="tab:red",
                    linestyle="--",
                )
            )
    _draw_markers(ax, stops, detections)
    if world.bounds_m is not None:
        x_min, y_min, x_max, y_max = world.bounds_m
        ax.set_xlim(x_min, x_max)
        ax.set_ylim(y_min, y_max)
        ax.set_aspect("equal")
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    return _save(figure, path)


def _save_time_series(
    path: Path,
    height_in: float,
    t_s: FloatArray,
    series: Sequence[tuple[str, FloatArray, float | None]],
    colour: str,
    stop_intervals: Sequence[tuple[float, float]],
    title: str,
) -> Path:
    """One panel per ``(y label, values, target or None)``, stops shaded, targets dashed."""
    figure = _new_figure(8, height_in)
    axes = figure.subplots(len(series), 1, sharex=True)
    for ax, (name, values, target) in zip(axes, series, strict=True):
        ax.plot(t_s, values, color=colour)
        for index, (t0, t1) in enumerate(stop_intervals):
            label = "stop" if index == 0 else None
            ax.axvspan(t0, t1, color="tab:red", alpha=0.12, label=label)
        if target is not None:
            ax.axhline(target, color="black", linestyle="--", linewidth=0.8, label="goal")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    return _save(figure, path)


def plot_pose(
    path: Path,
    samples: Sequence[TrajectorySample],
    stop_intervals: Sequence[tuple[float, float]] = (),
    goal: Pose2D | None = None,
    title: str = "",
) -> Path:
    """x, y (m) and θ (degrees, unwrapped) over time, stops shaded, the goal's values dashed
    (thesis Figs. 4.9-4.10); returns ``path`` (PNG)."""
    columns = trajectory_arrays(samples)
    theta_deg = np.degrees(np.unwrap(columns["theta_rad"]))
    series = (
        ("x (m)", columns["x_m"], None if goal is None else goal.x_m),
        ("y (m)", columns["y_m"], None if goal is None else goal.y_m),
        ("θ (deg)", theta_deg, None if goal is None else math.degrees(goal.theta_rad)),
    )
    return _save_time_series(path, 6.5, columns["t_s"], series, "tab:blue", stop_intervals, title)


def plot_velocity(
    path: Path,
    samples: Sequence[TrajectorySample],
    stop_intervals: Sequence[tuple[float, float]] = (),
    title: str = "",
) -> Path:
    """The commanded v (m/s) and ω (rad/s) over time, stops shaded (thesis Fig. 4.11);
    returns ``path`` (PNG)."""
    columns = trajectory_arrays(samples)
    series = (
        ("v (m/s)", columns["v_mps"], None),
        ("ω (rad/s)", columns["omega_radps"], None),
    )
    return _save_time_series(path, 4.5, columns["t_s"], series, "tab:orange", stop_intervals, title)


def plot_mission(
    out_dir: Path,
    names: tuple[str, str, str],
    world: WorldMap,
    samples: Sequence[TrajectorySample],
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    goal_tolerance_m: float | None = None,
    stops: Sequence[StopLike] = (),
    detections: Sequence[MapMarker] = (),
    title: str = "",
) -> list[Path]:
    """A mission's three figures in ``out_dir``, named by ``names``: the map with the path,
    :func:`plot_pose` and :func:`plot_velocity`.

    Each stop is a square on the map (``stop k: label``, where the robot stood) and a shaded
    interval in the time plots. Returns the three paths.
    """
    markers = [
        MapMarker(s.pose.x_m, s.pose.y_m, f"stop {k}: {s.label}")
        for k, s in enumerate(stops)
        if s.pose is not None
    ]
    intervals = [(s.t_start, s.t_end) for s in stops]
    map_png, pose_png, velocity_png = names
    return [
        plot_map(
            out_dir / map_png,
            world,
            {"path": samples},
            start,
            goal,
            goal_tolerance_m,
            markers,
            detections,
            title=title,
        ),
        plot_pose(out_dir / pose_png, samples, intervals, goal),
        plot_velocity(out_dir / velocity_png, samples, intervals),
    ]


def plot_success_by_difficulty(
    path: Path,
    difficulty: Sequence[float],
    successes: Mapping[str, Sequence[bool]],
    x_label: str,
    bins: int = 10,
    title: str = "Success against difficulty",
) -> Path:
    """Success rate per difficulty bin, one line per controller, and each world's outcome.

    Args:
        path: the PNG to write.
        difficulty: one value per world (larger = harder).
        successes: controller name → one outcome per world, in the order of ``difficulty``.
        x_label: what the difficulty is, with its unit.
        bins: the worlds are split into this many bins of equal count by difficulty.
        title: the figure's title.
    """
    values = np.asarray(difficulty, dtype=np.float64)
    order = np.argsort(values, kind="stable")
    groups = [g for g in np.array_split(order, max(1, min(bins, values.size))) if g.size]
    figure = _new_figure(7.0, 4.0)
    ax = figure.add_subplot(1, 1, 1)
    for k, (name, outcome) in enumerate(successes.items()):
        ok = np.asarray(outcome, dtype=bool)
        colour = _PATH_COLOURS[k % len(_PATH_COLOURS)]
        centres = [float(values[g].mean()) for g in groups]
        rates = [float(ok[g].mean()) for g in groups]
        ax.plot(centres, rates, "o-", color=colour, label=name)
        # each world's outcome as a tick at 1 (success) or 0 (failure), jittered per line
        ax.plot(values, ok.astype(float) + 0.02 * (k - 1), "|", color=colour, alpha=0.4)
    ax.set_xlabel(x_label)
    ax.set_ylabel(f"success rate (bins of {groups[0].size} worlds)" if groups else "success")
    ax.set_ylim(-0.08, 1.08)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")
    return _save(figure, path)
