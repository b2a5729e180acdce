"""The navigate-and-interact mission over fakes and over the 2D simulator."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from tests.fakes import detection_at

from lcfusion.adapters.sim.world2d_spec import load_world_spec
from lcfusion.app.bootstrap import build_oracle_2d, build_sim_2d
from lcfusion.app.cli import main
from lcfusion.app.mission import (
    InterestConfig,
    MissionConfig,
    run_mission,
    write_trajectory_csv,
)
from lcfusion.app.navigate2d import run_navigate_2d
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.navigation import integrate_pose
from lcfusion.core.types import LaserScan, Pose2D, Twist


class FakeWorld:
    """Source, base and clock in one: an empty world, perfect odometry, optional stale scans."""

    def __init__(self, stale_after_s: float | None = None, collisions: int = 0) -> None:
        self.t = 0.0
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.command = Twist()
        self.sent: list[Twist] = []
        self.stale_after_s = stale_after_s
        self.collisions = collisions

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.pose = integrate_pose(self.pose, self.command, seconds)
        self.t += seconds

    def send(self, command: Twist) -> None:
        self.command = command
        self.sent.append(command)

    def read(self) -> SensorFrame | None:
        stamp = self.t
        if self.stale_after_s is not None and self.t > self.stale_after_s:
            stamp = self.stale_after_s
        scan = LaserScan(
            stamp, "laser", -math.pi / 2, math.pi / 180, 0.05, 8.0, np.full(181, math.inf)
        )
        return SensorFrame(stamp, scan, pose=self.pose, collisions=self.collisions)


def _detector_at(x_m: float, label: str = "carton", score: float = 0.9):
    """Reports an object at world (x_m, 0) whenever it is ahead of the robot."""

    def detect(frame: SensorFrame) -> FrameResult:
        assert frame.pose is not None
        distance = x_m - frame.pose.x_m
        found = [detection_at(label, score, distance)] if distance > 0 else []
        return FrameResult(frame.stamp_s, detections=found)

    return detect


def test_mission_stops_once_per_object_for_the_dwell_time() -> None:
    world = FakeWorld()
    config = MissionConfig(goal=(4.0, 0.0, 0.0), interest=InterestConfig(dwell_s=10.0))
    captured: list[int] = []

    def capture(frame: SensorFrame, detection: object, index: int) -> str:
        captured.append(index)
        return f"stop_{index}.png"

    result = run_mission(world, world, world, config, _detector_at(2.0), capture)
    assert result.goal_reached
    assert result.end_reason == "goal_reached"
    assert len(result.stops) == 1
    stop = result.stops[0]
    assert stop.label == "carton"
    assert stop.t_end - stop.t_start == pytest.approx(10.0, abs=0.11)
    assert stop.distance_m <= 1.5
    assert stop.image == "stop_0.png"
    assert captured == [0]
    dwell = [s for s in result.trajectory if s.mode == "dwell"]
    assert dwell
    assert all(s.v_mps == 0.0 and s.omega_radps == 0.0 for s in dwell)
    assert result.final_pose is not None
    assert result.final_pose.x_m == pytest.approx(4.0, abs=0.15)
    assert world.sent[-1] == Twist()


def _walker_ahead(track_id: int | None):
    """A person 1 m ahead of the robot wherever it goes (walking with it), on one track."""

    def detect(frame: SensorFrame) -> FrameResult:
        found = dataclasses.replace(detection_at("person", 0.9, 1.0), track_id=track_id)
        return FrameResult(frame.stamp_s, detections=[found])

    return detect


def test_a_tracked_object_stops_the_robot_once_however_far_it_walks() -> None:
    config = MissionConfig(goal=(6.0, 0.0, 0.0), interest=InterestConfig(dwell_s=1.0))
    untracked = FakeWorld()
    again = run_mission(untracked, untracked, untracked, config, _walker_ahead(None))
    # Untracked, the walker is a new object each time it is more than 1 m from the last stop.
    assert len(again.stops) >= 3
    tracked = FakeWorld()
    once = run_mission(tracked, tracked, tracked, config, _walker_ahead(7))
    assert once.goal_reached
    assert [stop.label for stop in once.stops] == ["person"]


def test_a_track_confirmed_after_its_stop_takes_the_stop_over() -> None:
    # The first detection comes before its track is confirmed (no id); the track that then
    # carries the object (id 5) is not stopped at again when the object walks on.
    calls = []

    def detect(frame: SensorFrame) -> FrameResult:
        calls.append(frame.stamp_s)
        track_id = None if len(calls) == 1 else 5
        found = dataclasses.replace(detection_at("person", 0.9, 1.0), track_id=track_id)
        return FrameResult(frame.stamp_s, detections=[found])

    config = MissionConfig(goal=(6.0, 0.0, 0.0), interest=InterestConfig(dwell_s=1.0))
    world = FakeWorld()
    result = run_mission(world, world, world, config, detect)
    assert result.goal_reached
    assert len(result.stops) == 1


def test_detections_that_do_not_qualify_do_not_stop_the_robot() -> None:
    config = MissionConfig(
        goal=(4.0, 0.0, 0.0),
        interest=InterestConfig(labels=("oscilloscope",), min_score=0.5),
    )
    for detector in (_detector_at(2.0, "carton"), _detector_at(2.0, "oscilloscope", 0.2)):
        world = FakeWorld()
        result = run_mission(world, world, world, config, detector)
        assert result.goal_reached
        assert result.stops == []


def test_watchdog_holds_the_robot_when_the_scan_goes_stale() -> None:
    world = FakeWorld(stale_after_s=1.0)
    result = run_mission(world, world, world, MissionConfig(goal=(10.0, 0.0, 0.0), timeout_s=5))
    assert result.end_reason == "timeout"
    late = [s for s in result.trajectory if s.t_s > 1.6]
    assert late
    assert all(s.mode == "watchdog" and s.v_mps == 0.0 for s in late)
    assert result.collisions == 0


class BlockingWorld(FakeWorld):
    """A live source's behaviour: after ``stale_after_s`` no scan comes; each read waits its
    frame timeout (``wait_s``) and then hands back the last frame. Commands are logged with
    the world's time when they are sent."""

    def __init__(self, stale_after_s: float, wait_s: float) -> None:
        super().__init__(stale_after_s=stale_after_s)
        self.wait_s = wait_s
        self.sent_at: list[tuple[float, Twist]] = []

    def read(self) -> SensorFrame | None:
        if self.t > self.stale_after_s:
            self.sleep(self.wait_s)
        return super().read()

    def send(self, command: Twist) -> None:
        super().send(command)
        self.sent_at.append((self.t, command))


def test_no_command_moves_the_robot_on_a_scan_older_than_the_watchdog_timeout() -> None:
    # Scans stop at 1 s; each read then blocks 0.45 s and returns the last frame. A moving
    # command sent later than 1 s + the 0.5 s timeout would act on a scan too old to trust.
    world = BlockingWorld(stale_after_s=1.0, wait_s=0.45)
    run_mission(world, world, world, MissionConfig(goal=(10.0, 0.0, 0.0), timeout_s=4))
    assert any(c.linear_mps > 0.0 for t, c in world.sent_at if t < 1.0)
    late = [c for t, c in world.sent_at if t > 1.5 + 1e-9]
    assert late
    assert all(c == Twist() for c in late)


def test_collisions_reported_by_the_source_reach_the_result() -> None:
    world = FakeWorld(collisions=3)
    result = run_mission(world, world, world, MissionConfig(goal=(0.5, 0.0, 0.0)))
    assert result.collisions == 3


def test_trajectory_csv_has_the_documented_columns(tmp_path: Path) -> None:
    world = FakeWorld()
    result = run_mission(world, world, world, MissionConfig(goal=(1.0, 0.0, 0.0)))
    path = write_trajectory_csv(tmp_path / "t.csv", result.trajectory)
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["t_s", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps", "mode"]
    assert len(rows) == len(result.trajectory) + 1


def test_thesis_proof_of_concept_reaches_the_goal_with_a_stop(tmp_path: Path) -> None:
    goal = (5.0, 5.2, math.radians(15.0))
    sim = build_sim_2d()
    # the thesis' controller in the thesis' world; lcfusion's planner passes the carton on its
    # other side, beyond the camera's view at 1.5 m (test_map_navigation covers it)
    result = run_navigate_2d(tmp_path, sim, build_oracle_2d(sim), goal=goal, controller="thesis")
    assert result.goal_reached
    assert result.collisions == 0
    pose = result.final_pose
    assert pose is not None
    assert math.hypot(pose.x_m - 5.0, pose.y_m - 5.2) < 0.15
    assert abs(pose.theta_rad - goal[2]) < math.radians(5.0)
    assert [s.label for s in result.stops] == ["carton"]
    assert result.stops[0].t_end - result.stops[0].t_start == pytest.approx(10.0, abs=0.11)
    for name in (
        "path.png",
        "pose_vs_time.png",
        "velocity_vs_time.png",
        "stop_0.png",
        "trajectory.csv",
    ):
        assert (tmp_path / name).stat().st_size > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["goal_reached"] is True
    assert summary["stops"][0]["label"] == "carton"


def test_cli_runs_the_proof_of_concept(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "navigate-2d",
            "--goal",
            "5",
            "5.2",
            "15",
            "--controller",
            "thesis",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith("goal_reached")
    assert "stop: carton" in out


def test_world_file_errors_name_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "world.yaml"
    bad.write_text("boxes: [[1, 2, 3]]\nrobot_radius: 0.3\n")
    assert main(["navigate-2d", "--world", str(bad), "--out", str(tmp_path)]) == 2
    assert (
        f"error: invalid world file {bad}: field 'boxes.0.3': Field required"
        in capsys.readouterr().err
    )


def test_world_file_runs_a_custom_room(tmp_path: Path) -> None:
    world = tmp_path / "corridor.yaml"
    world.write_text(
        "room: [-1, -1, 6, 1]\nboxes: [[2.5, 0.55, 0.4, 0.4, 0]]\nobjects: []\nstart: [0, 0, 0]\n"
    )
    sim = build_sim_2d(load_world_spec(world))
    result = run_navigate_2d(tmp_path / "out", sim, build_oracle_2d(sim), goal=(5.0, 0.0, 0.0))
    assert result.goal_reached
    assert result.stops == []
