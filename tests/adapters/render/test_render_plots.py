"""Navigation figures: PNG files with the map, the paths, the stops and the time series."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lcfusion.adapters.render import plot_map, plot_mission, plot_pose
from lcfusion.adapters.sim.kinematic2d import LabelledObject, World2D
from lcfusion.adapters.sim.maps import scenario_map, world2d_map
from lcfusion.adapters.sim.scenario import load_scenario
from lcfusion.core.navigation import TrajectorySample
from lcfusion.core.types import Pose2D
from lcfusion.core.world_map import MapMarker, WorldMap

#: matplotlib's colours, RGB.
TAB_BLUE = (31, 119, 180)
TAB_RED = (214, 39, 40)
OBSTACLE = (0xC8, 0xA0, 0x6E)
OBJECT = (0xFF, 0xB3, 0x47)
#: tab:red at alpha 0.12 over white: the shaded stop intervals.
STOP_SHADE = tuple(round(0.12 * c + 0.88 * 255) for c in TAB_RED)


@dataclass(frozen=True)
class Stop:
    label: str
    t_start: float
    t_end: float
    pose: Pose2D | None


def _samples() -> list[TrajectorySample]:
    return [
        TrajectorySample(
            0.1 * k, 0.05 * k, 0.04 * k, 0.02 * k, 0.1, 0.5, "dwell" if 10 <= k < 20 else "go"
        )
        for k in range(40)
    ]


def _read(path: Path) -> np.ndarray:
    picture = cv2.imread(str(path))
    assert picture is not None, path
    return np.ascontiguousarray(picture[:, :, ::-1])


def _count(picture: np.ndarray, colour: tuple[int, ...], tolerance: int = 2) -> int:
    return int(np.all(np.abs(picture.astype(int) - colour) <= tolerance, axis=2).sum())


def _world() -> World2D:
    return World2D.room(
        -1, -1, 3, 3, boxes=[(1.0, 1.5, 0.4, 0.4, 0.2)], objects=[LabelledObject("carton", 2, 0.5)]
    )


def test_a_mission_writes_its_three_figures_with_path_stops_and_shading(tmp_path: Path) -> None:
    names = ("path.png", "pose_vs_time.png", "velocity_vs_time.png")
    stops = [Stop("carton", 1.0, 2.0, Pose2D(0.5, 0.4, 0.1)), Stop("box", 3.0, 3.5, None)]
    written = plot_mission(
        tmp_path / "out",
        names,
        world2d_map(_world()),
        _samples(),
        Pose2D(0, 0, 0),
        Pose2D(2, 1.6, math.radians(15)),
        stops=stops,
    )
    assert [p.name for p in written] == list(names)
    path_png, pose_png, velocity_png = (_read(p) for p in written)
    assert min(path_png.shape[:2]) > 400
    assert _count(path_png, TAB_BLUE) > 200  # the path
    assert _count(path_png, OBJECT) > 100  # the carton
    assert _count(path_png, TAB_RED) > 50  # the goal and the stop square
    for series in (pose_png, velocity_png):
        assert _count(series, STOP_SHADE) > 2000
        assert len(np.unique(series.reshape(-1, 3), axis=0)) > 50


def test_the_time_plots_shade_nothing_without_stops(tmp_path: Path) -> None:
    picture = _read(plot_pose(tmp_path / "pose.png", _samples()))
    assert _count(picture, STOP_SHADE) == 0
    assert _count(picture, TAB_BLUE) > 300


def test_a_scenario_room_shows_its_obstacles_objects_and_detections(tmp_path: Path) -> None:
    scenario = load_scenario()
    world = scenario_map(scenario)
    assert world.bounds_m is not None
    goal = scenario.mission.goal
    base = _read(plot_map(tmp_path / "a.png", world, {}, goal=Pose2D(goal.x_m, goal.y_m, 0.0)))
    marked = _read(
        plot_map(
            tmp_path / "b.png",
            world,
            {},
            goal=Pose2D(goal.x_m, goal.y_m, 0.0),
            goal_tolerance_m=goal.position_tolerance_m,
            detections=[MapMarker(1.0, 1.0, "chair"), MapMarker(1.1, 1.0)],
            title="room",
        )
    )
    assert _count(base, OBSTACLE) > 500
    assert _count(base, OBJECT) > 200
    assert base.shape[:2] != marked.shape[:2] or np.any(base != marked)


def test_several_paths_share_one_map_in_different_colours(tmp_path: Path) -> None:
    samples = _samples()
    shifted = [TrajectorySample(s.t_s, s.x_m, s.y_m + 1.0, 0, 0, 0, "go") for s in samples]
    picture = _read(
        plot_map(
            tmp_path / "sub" / "paths.png",
            WorldMap(circles_m=np.array([[1.0, 0.2, 0.3]])),
            {"a": samples, "b": shifted, "empty": []},
            robot_radius_m=0.3,
        )
    )
    assert _count(picture, TAB_BLUE) > 200
    assert _count(picture, (148, 103, 189)) > 200  # tab:purple, the second path
    assert _count(picture, OBSTACLE) > 100
