"""Missions with the map planner in the 2D simulator: dead ends, unreachable goals, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim, LaserSpec, OdometryDrift, World2D
from lcfusion.adapters.sim.scenario import load_scenario
from lcfusion.app.demo.run import mission_config_for
from lcfusion.app.mission import MissionConfig, run_mission
from lcfusion.core.navigation import ControllerConfig, Mode, NavigationController
from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import NavigationError

LASER = LaserSpec(fov_deg=270.0, resolution_deg=1.0, range_max_m=8.0)
# A U-shaped dead end facing the robot, the goal behind its closed end: the field's pull goes
# straight into the pocket, where the repulsion cancels it (a local minimum).
TRAP = World2D.from_shapes(
    walls=[(2.0, -1.5, 2.0, 1.5), (0.8, 1.5, 2.0, 1.5), (0.8, -1.5, 2.0, -1.5)]
)
GOAL = (4.5, 0.0, 0.0)


def controller(config: ControllerConfig) -> ControllerConfig:
    return config.model_copy(
        update={"potential": config.potential.model_copy(update={"robot_radius_m": 0.25})}
    )


def trap_sim() -> Kinematic2DSim:
    return Kinematic2DSim(TRAP, Pose2D(0.0, 0.0, 0.0), robot_radius_m=0.25, laser=LASER)


def test_the_planner_leads_the_field_out_of_a_dead_end() -> None:
    sim = trap_sim()
    mission = MissionConfig(goal=GOAL, controller=controller(ControllerConfig()), timeout_s=80.0)
    result = run_mission(sim, sim, sim, mission)
    assert result.goal_reached, result.end_reason
    assert result.collisions == 0
    # the robot went around the wall's ends, never deep into the pocket
    xs = np.array([s.x_m for s in result.trajectory])
    ys = np.array([s.y_m for s in result.trajectory])
    inside = (xs > 1.2) & (xs < 2.0) & (np.abs(ys) < 1.2)
    assert not inside.any()


def test_the_thesis_field_alone_is_caught_in_the_same_dead_end() -> None:
    sim = trap_sim()
    thesis = ControllerConfig.thesis(robot_radius_m=0.25)
    mission = MissionConfig(goal=GOAL, controller=thesis, timeout_s=40.0)
    result = run_mission(sim, sim, sim, mission)
    assert not result.goal_reached


def test_an_unreachable_goal_ends_the_mission_with_no_path_and_the_robot_stopped() -> None:
    # the goal stands inside a closed box of walls
    box = World2D.room(3.0, -1.0, 5.0, 1.0)
    sim = Kinematic2DSim(box, Pose2D(0.0, 0.0, 0.0), robot_radius_m=0.25, laser=LASER)
    mission = MissionConfig(
        goal=(4.0, 0.0, 0.0), controller=controller(ControllerConfig()), timeout_s=120.0
    )
    result = run_mission(sim, sim, sim, mission)
    assert result.end_reason == "no_path"
    assert result.sim_seconds < 60.0
    assert result.collisions == 0
    assert result.trajectory[-1].mode == Mode.NO_PATH.value
    assert result.trajectory[-1].v_mps == 0.0


def test_a_path_blocked_by_a_new_obstacle_is_replanned_around_it() -> None:
    config = controller(ControllerConfig())
    nav = NavigationController(config)
    nav.set_goal(Pose2D(*GOAL))
    free = Kinematic2DSim(World2D(), Pose2D(0.0, 0.0, 0.0), robot_radius_m=0.25, laser=LASER)
    frame = free.read()
    assert frame is not None
    nav.step(0.0, frame.scan, frame.pose)
    planner = nav.planner
    assert planner is not None
    assert planner.path_xy is not None
    assert np.abs(planner.path_xy[:, 1]).max() < 0.1  # straight at the goal
    plans = planner.plans
    # a wall appears across the straight line: the next step replans at once, around it
    wall = World2D.from_shapes(walls=[(2.5, -1.0, 2.5, 1.0)])
    blocked = Kinematic2DSim(wall, Pose2D(0.0, 0.0, 0.0), robot_radius_m=0.25, laser=LASER)
    frame = blocked.read()
    assert frame is not None
    nav.step(0.1, frame.scan, frame.pose)
    assert planner.plans == plans + 1
    assert np.abs(planner.path_xy[:, 1]).max() > 1.0


def test_odometry_drift_grows_with_the_distance_travelled_and_repeats_with_the_seed() -> None:
    drift = OdometryDrift(distance_fraction=0.01, heading_rad_per_m=math.radians(0.5))

    def drive(seed: int) -> tuple[Pose2D, Pose2D]:
        sim = Kinematic2DSim(World2D(), robot_radius_m=0.25, seed=seed, drift=drift)
        sim.send(Twist(0.5, 0.0))
        sim.sleep(20.0)  # 10 m straight
        return sim.pose, sim.odometry

    truth, odometry = drive(3)
    assert truth.x_m == 10.0 or math.isclose(truth.x_m, 10.0, rel_tol=1e-9)
    assert math.isclose(abs(odometry.theta_rad), math.radians(5.0), rel_tol=1e-6)
    error = math.hypot(odometry.x_m - truth.x_m, odometry.y_m - truth.y_m)
    assert 0.3 < error < 1.0  # 1 % of 10 m along, and ≈ 0.44 m across from the turn
    assert drive(3)[1] == odometry
    still = Kinematic2DSim(World2D(), robot_radius_m=0.25, drift=drift)
    still.sleep(5.0)
    assert still.odometry == still.pose  # no motion, no drift


def test_dropped_beams_are_invalid_and_their_share_is_as_configured() -> None:
    laser = LASER.model_copy(update={"dropout_fraction": 0.02})
    wall = World2D.room(-3.0, -3.0, 3.0, 3.0)
    sim = Kinematic2DSim(wall, robot_radius_m=0.25, laser=laser, seed=1)
    dropped = [np.isnan(sim.scan().ranges_m).mean() for _ in range(50)]
    assert 0.01 < float(np.mean(dropped)) < 0.03
    clean = Kinematic2DSim(wall, robot_radius_m=0.25, laser=LASER).scan().ranges_m
    assert not np.isnan(clean).any()


def test_controllers_by_name_are_the_three_presets_and_others_are_refused() -> None:
    assert ControllerConfig.preset("lcfusion") == ControllerConfig()
    assert ControllerConfig.preset("lcfusion-reactive") == ControllerConfig.reactive()
    assert ControllerConfig.preset("thesis") == ControllerConfig.thesis()
    assert not ControllerConfig.reactive().planner.enabled
    with pytest.raises(NavigationError, match="unknown controller 'dwa'"):
        ControllerConfig.preset("dwa")


def test_a_simulator_mission_drives_the_controller_its_scenario_names() -> None:
    scenario = load_scenario("thesis_lab")
    assert scenario.mission.controller == "lcfusion-reactive"
    assert not mission_config_for(scenario).controller.planner.enabled
    planned = scenario.model_copy(
        update={"mission": scenario.mission.model_copy(update={"controller": "lcfusion"})}
    )
    config = mission_config_for(planned).controller
    assert config.planner.enabled
    assert config.control_period_s == pytest.approx(1.0 / scenario.laser.rate_hz)
