"""Navigation plots as PNG files (matplotlib, Agg backend, no display needed).

The figures follow the reference thesis' Figs. 4.7–4.11: the path over the obstacle map,
x/y/θ over time, and the commanded v/ω over time. Inputs are
:class:`~lcfusion.core.navigation.TrajectorySample` lists and a
:class:`~lcfusion.adapters.sim.kinematic2d.World2D` (world frame, metres).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lcfusion.adapters.sim.kinematic2d import World2D
from lcfusion.core.navigation.trajectory import TrajectorySample, trajectory_arrays
from lcfusion.core.types import Pose2D

__all__ = ["plot_mission", "plot_paths"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_world(ax: Any, world: World2D) -> None:
    from matplotlib.patches import Circle

    for x, y, r in world.circles_m:
        ax.add_patch(Circle((x, y), r, color="0.35", lw=0))
    for x0, y0, x1, y1 in world.segments_m:
        ax.plot([x0, x1], [y0, y1], color="0.2", lw=1.5)
    for obj in world.objects:
        ax.add_patch(Circle((obj.x_m, obj.y_m), obj.radius_m, color="tab:orange", lw=0))
        ax.annotate(obj.label, (obj.x_m, obj.y_m + obj.radius_m + 0.1), ha="center", fontsize=8)


def _draw_pose(ax: Any, pose: Pose2D, color: str, label: str) -> None:
    ax.plot([pose.x_m], [pose.y_m], marker="o", color=color, ms=6, label=label)
    ax.arrow(
        pose.x_m,
        pose.y_m,
        0.4 * math.cos(pose.theta_rad),
        0.4 * math.sin(pose.theta_rad),
        color=color,
        head_width=0.1,
        length_includes_head=True,
    )


def plot_paths(
    path: Path,
    world: World2D,
    trajectories: Mapping[str, Sequence[TrajectorySample]],
    start: Pose2D | None = None,
    goal: Pose2D | None = None,
    stops: Sequence[Pose2D] = (),
    title: str = "",
    robot_radius_m: float | None = None,
) -> Path:
    """Draw one or more named paths over the world's obstacles; returns ``path`` (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    _draw_world(ax, world)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple"]
    for i, (name, samples) in enumerate(trajectories.items()):
        if not samples:
            continue
        cols = trajectory_arrays(samples)
        color = colors[i % len(colors)]
        ax.plot(cols["x_m"], cols["y_m"], color=color, lw=1.5, label=name)
        if robot_radius_m is not None:
            from matplotlib.patches import Circle

            last = samples[-1]
            ax.add_patch(Circle((last.x_m, last.y_m), robot_radius_m, fill=False, color=color))
    if start is not None:
        _draw_pose(ax, start, "tab:green", "start")
    if goal is not None:
        _draw_pose(ax, goal, "black", "goal")
    for k, stop in enumerate(stops):
        ax.plot(
            [stop.x_m],
            [stop.y_m],
            marker="s",
            color="tab:orange",
            ms=7,
            label="stop" if k == 0 else None,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_mission(
    out_dir: Path,
    world: World2D,
    samples: Sequence[TrajectorySample],
    start: Pose2D,
    goal: Pose2D,
    stops: Sequence[Pose2D] = (),
) -> list[Path]:
    """Write ``path.png``, ``pose_vs_time.png`` (x, y, θ) and ``velocity_vs_time.png`` (v, ω).

    Dwell and other modes are shaded in the time plots so stops are visible.
    """
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        plot_paths(
            out_dir / "path.png", world, {"robot": samples}, start, goal, stops, title="Path"
        )
    ]
    cols = trajectory_arrays(samples)
    t = cols["t_s"]
    dwell = np.array([s.mode == "dwell" for s in samples], dtype=bool)

    def shade(ax: Any) -> None:
        if dwell.any():
            ax.fill_between(
                t,
                0,
                1,
                where=dwell,
                transform=ax.get_xaxis_transform(),
                color="tab:orange",
                alpha=0.2,
                label="dwell",
            )

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for ax, key, label, target in zip(
        axes,
        ("x_m", "y_m", "theta_rad"),
        ("x (m)", "y (m)", "θ (deg)"),
        (goal.x_m, goal.y_m, math.degrees(goal.theta_rad)),
        strict=True,
    ):
        values = np.degrees(np.unwrap(cols[key])) if key == "theta_rad" else cols[key]
        ax.plot(t, values, color="tab:blue")
        ax.axhline(target, color="black", ls="--", lw=0.8, label="goal")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        shade(ax)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.savefig(out_dir / "pose_vs_time.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    written.append(out_dir / "pose_vs_time.png")

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(t, cols["v_mps"], color="tab:blue")
    axes[0].set_ylabel("v (m/s)")
    axes[1].plot(t, cols["omega_radps"], color="tab:red")
    axes[1].set_ylabel("ω (rad/s)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        shade(ax)
    fig.savefig(out_dir / "velocity_vs_time.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    written.append(out_dir / "velocity_vs_time.png")
    return written
