"""Navigation plots are written as PNG files."""

from __future__ import annotations

import math
from pathlib import Path

from lcfusion.adapters.render_nav import plot_mission, plot_paths
from lcfusion.adapters.sim.kinematic2d import LabelledObject, World2D
from lcfusion.core.navigation import TrajectorySample
from lcfusion.core.types import Pose2D

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _samples() -> list[TrajectorySample]:
    return [
        TrajectorySample(
            0.1 * k, 0.05 * k, 0.04 * k, 0.1, 0.5, 0.0, "dwell" if 10 <= k < 20 else "potential"
        )
        for k in range(40)
    ]


def test_mission_plots_are_pngs(tmp_path: Path) -> None:
    world = World2D.room(
        -1,
        -1,
        3,
        3,
        boxes=[(1.0, 1.5, 0.4, 0.4, 0.2)],
        objects=[LabelledObject("carton", 2.0, 0.5)],
    )
    written = plot_mission(
        tmp_path,
        world,
        _samples(),
        Pose2D(0, 0, 0),
        Pose2D(2, 1.6, math.radians(15)),
        [Pose2D(0.5, 0.4, 0.1)],
    )
    assert [p.name for p in written] == ["path.png", "pose_vs_time.png", "velocity_vs_time.png"]
    for path in written:
        assert path.read_bytes()[:8] == PNG_MAGIC


def test_several_paths_share_one_plot(tmp_path: Path) -> None:
    path = plot_paths(
        tmp_path / "sub" / "paths.png", World2D(), {"a": _samples(), "b": []}, robot_radius_m=0.3
    )
    assert path.read_bytes()[:8] == PNG_MAGIC
