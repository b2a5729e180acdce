"""The navigation controller: switch and hysteresis, goal handling, watchdog, stall, guard."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.navigation import (
    ControllerConfig,
    DiffDriveLimits,
    GuardConfig,
    Mode,
    NavigationController,
    SwitchConfig,
    wheel_speeds,
)
from lcfusion.core.navigation.controller import arc_free_distance
from lcfusion.core.types import LaserScan, Pose2D, Twist
from lcfusion.errors import NavigationError

FAR_GOAL = Pose2D(100.0, 0.0, 0.0)


def ring_scan(range_m: float, stamp_s: float = 0.0, n: int = 181) -> LaserScan:
    """Every beam of a 180° scan returns ``range_m``."""
    return LaserScan(
        stamp_s, "laser", -math.pi / 2, math.pi / (n - 1), 0.05, 8.0, np.full(n, range_m)
    )


def empty_scan(stamp_s: float = 0.0) -> LaserScan:
    return ring_scan(math.inf, stamp_s)


def thesis_with_hysteresis(hysteresis_m: float) -> NavigationController:
    config = ControllerConfig.thesis()
    config = config.model_copy(
        update={"switch": SwitchConfig(d_threshold_m=1.0, hysteresis_m=hysteresis_m)}
    )
    controller = NavigationController(config)
    controller.set_goal(FAR_GOAL)
    return controller


def test_switch_uses_p_control_only_outside_threshold_plus_hysteresis() -> None:
    controller = thesis_with_hysteresis(0.25)
    pose = Pose2D(0.0, 0.0, 0.0)
    modes = []
    for t, clearance in enumerate([2.0, 1.1, 0.9, 1.1, 1.2, 1.3, 0.99]):
        modes.append(controller.step(float(t), ring_scan(clearance, float(t)), pose).mode)
    assert modes == [
        Mode.P_CONTROL,  # nothing within D + h
        Mode.P_CONTROL,  # between D and D + h: keep
        Mode.POTENTIAL,  # inside D
        Mode.POTENTIAL,  # between: keep
        Mode.POTENTIAL,
        Mode.P_CONTROL,  # beyond D + h
        Mode.POTENTIAL,
    ]


def test_bare_thesis_switch_chatters_where_hysteresis_does_not() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    clearances = [1.05, 0.95] * 5  # noise around D_threshold = 1 m
    for hysteresis, expected_switches in ((0.0, 9), (0.25, 0)):
        controller = thesis_with_hysteresis(hysteresis)
        modes = [
            controller.step(float(t), ring_scan(c, float(t)), pose).mode
            for t, c in enumerate(clearances)
        ]
        switches = sum(a is not b for a, b in itertools.pairwise(modes))
        assert switches == expected_switches


def test_p_control_drives_at_the_goal_and_potential_field_turns_away() -> None:
    controller = NavigationController(ControllerConfig.thesis())
    controller.set_goal(Pose2D(5.0, 5.0, 0.0))
    out = controller.step(0.0, empty_scan(), Pose2D(0.0, 0.0, 0.0))
    assert out.mode is Mode.P_CONTROL
    assert out.twist.angular_radps > 0.0  # goal is 45° to the left
    assert out.twist.linear_mps > 0.0


def test_watchdog_stops_the_robot_on_a_stale_scan_or_missing_odometry() -> None:
    controller = NavigationController(ControllerConfig())
    controller.set_goal(FAR_GOAL)
    pose = Pose2D(0.0, 0.0, 0.0)
    moving = controller.step(1.0, empty_scan(1.0), pose)
    assert moving.twist.linear_mps > 0.0
    stale = controller.step(2.0, empty_scan(1.0), pose)
    assert stale.mode is Mode.WATCHDOG
    assert stale.twist == Twist(0.0, 0.0)
    old_odometry = controller.step(3.0, empty_scan(3.0), pose, pose_stamp_s=2.0)
    assert old_odometry.mode is Mode.WATCHDOG
    assert controller.step(4.0, empty_scan(4.0), None).twist == Twist(0.0, 0.0)
    assert controller.step(5.0, None, pose).mode is Mode.WATCHDOG


def test_without_a_goal_the_robot_stays_still() -> None:
    out = NavigationController().step(0.0, empty_scan(), Pose2D(0.0, 0.0, 0.0))
    assert out.mode is Mode.IDLE
    assert out.twist == Twist()


def test_in_position_it_rotates_to_the_goal_yaw_then_stops_and_latches() -> None:
    controller = NavigationController(ControllerConfig())
    controller.set_goal(Pose2D(1.0, 1.0, math.radians(90)))
    rotating = controller.step(0.0, empty_scan(0.0), Pose2D(1.05, 1.0, 0.0))
    assert rotating.mode is Mode.ROTATE_TO_GOAL
    assert rotating.twist.linear_mps == 0.0
    assert rotating.twist.angular_radps > 0.0
    done = controller.step(0.1, empty_scan(0.1), Pose2D(1.05, 1.0, math.radians(88)))
    assert done.mode is Mode.GOAL_REACHED
    assert done.twist == Twist()
    # 0.3 m off: beyond the 0.15 m tolerance but within its 0.25 m release, still reached
    latched = controller.step(0.2, empty_scan(0.2), Pose2D(1.3, 1.0, math.radians(90)))
    assert latched.mode is Mode.GOAL_REACHED
    released = controller.step(0.3, empty_scan(0.3), Pose2D(1.5, 1.0, math.radians(90)))
    assert released.mode is not Mode.GOAL_REACHED


def test_a_stall_on_the_planned_path_blocks_it_and_the_planner_goes_around() -> None:
    # The robot is held in place (a gap narrower than the map says, a wheel stuck): after the
    # progress checker's 10 s the path ahead becomes a virtual obstacle and a new path, which
    # avoids it, is planned; the controller never escapes by boundary following.
    controller = NavigationController(ControllerConfig())
    goal = Pose2D(6.0, 0.0, 0.0)
    controller.set_goal(goal)
    pose = Pose2D(0.0, 0.0, 0.0)
    modes = [controller.step(0.1 * k, empty_scan(0.1 * k), pose).mode for k in range(105)]
    planner = controller.planner
    assert planner is not None
    assert planner.path_xy is not None
    assert planner.grid is not None
    assert controller.stalls == 1
    assert planner.blocks == 1
    assert Mode.ESCAPE not in modes
    grid = planner.grid
    blocked = np.argwhere(grid.virtual)
    assert blocked.size
    assert np.abs(planner.path_xy[:, 1]).max() > 0.2  # off the straight line now
    clearance = grid.clearance_m()
    cells = [grid.cell_of(x, y) for x, y in planner.path_xy[1:-1]]
    assert min(clearance[c] for c in cells) >= planner.lethal_m


def test_a_robot_that_does_not_move_is_found_stalled_and_escapes() -> None:
    controller = NavigationController(ControllerConfig.reactive())
    controller.set_goal(FAR_GOAL)
    pose = Pose2D(0.0, 0.0, 0.0)
    wall = ring_scan(0.6)
    modes = []
    for k in range(120):
        t = 0.1 * k
        modes.append(controller.step(t, ring_scan(0.6, t), pose).mode)
    assert wall.n_beams == 181
    assert controller.stalls == 1
    assert Mode.ESCAPE not in modes[:100]  # Nav2's default: 0.5 m within 10 s
    assert modes[-1] is Mode.ESCAPE


def test_thesis_controller_never_escapes() -> None:
    controller = NavigationController(ControllerConfig.thesis())
    controller.set_goal(FAR_GOAL)
    for k in range(300):
        controller.step(0.1 * k, ring_scan(0.6, 0.1 * k), Pose2D(0.0, 0.0, 0.0))
    assert controller.stalls == 0


def test_guard_stops_forward_motion_at_an_obstacle_ahead() -> None:
    ranges = np.full(181, math.inf)
    ranges[85:96] = 0.36  # a post 0.36 m ahead of a 0.30 m robot: 6 cm of room
    scan = LaserScan(0.0, "laser", -math.pi / 2, math.pi / 180, 0.05, 8.0, ranges)
    # the thesis' field drives on into it (its attraction dwarfs the repulsion) ...
    thesis = ControllerConfig.thesis()
    bare = NavigationController(thesis)
    bare.set_goal(FAR_GOAL)
    assert bare.step(0.0, scan, Pose2D(0.0, 0.0, 0.0)).twist.linear_mps > 0.0
    # ... and the same field with the guard stops and turns
    guarded = NavigationController(thesis.model_copy(update={"guard": GuardConfig(enabled=True)}))
    guarded.set_goal(FAR_GOAL)
    out = guarded.step(0.0, scan, Pose2D(0.0, 0.0, 0.0))
    assert out.mode is Mode.GUARD
    assert out.twist.linear_mps == 0.0
    assert out.twist.angular_radps != 0.0


def test_arc_free_distance_on_a_straight_line() -> None:
    points = np.array([[1.0, 0.0]])
    free = arc_free_distance(points, Twist(1.0, 0.0), 0.25, 2.0, n_samples=200)
    assert free == pytest.approx(0.75, abs=0.011)
    assert arc_free_distance(points, Twist(1.0, 0.0), 1.5, 2.0) == 0.0
    assert arc_free_distance(np.zeros((0, 2)), Twist(1.0, 0.0), 0.25, 2.0) == 2.0


def test_non_finite_goal_raises() -> None:
    with pytest.raises(NavigationError, match="goal x_m must be finite, got nan"):
        NavigationController().set_goal(Pose2D(math.nan, 0.0, 0.0))


@settings(max_examples=60, deadline=None)
@given(
    ranges=st.lists(st.floats(0.1, 9.0), min_size=19, max_size=19),
    x=st.floats(-5, 5),
    y=st.floats(-5, 5),
    theta=st.floats(-math.pi, math.pi),
    thesis=st.booleans(),
)
def test_commands_never_exceed_the_limits(
    ranges: list[float], x: float, y: float, theta: float, thesis: bool
) -> None:
    limits = DiffDriveLimits()
    config = ControllerConfig.thesis() if thesis else ControllerConfig()
    controller = NavigationController(config)
    controller.set_goal(Pose2D(3.0, -2.0, 1.0))
    scan_ranges = np.array(ranges)
    previous = Twist()
    for k in range(15):
        t = 0.1 * k
        scan = LaserScan(t, "laser", -math.pi / 2, math.pi / 18, 0.05, 8.0, np.roll(scan_ranges, k))
        out = controller.step(t, scan, Pose2D(x + 0.01 * k, y, theta))
        twist = out.twist
        v_left, v_right = wheel_speeds(twist, limits.wheel_separation_m)
        assert abs(twist.linear_mps) <= limits.max_linear_mps + 1e-9
        assert abs(twist.angular_radps) <= limits.max_angular_radps + 1e-9
        assert max(abs(v_left), abs(v_right)) <= limits.max_wheel_speed_mps + 1e-9
        # stops and guard interventions brake at once by design; all else is ramped
        if twist != Twist() and out.mode is not Mode.GUARD:
            dv = abs(twist.linear_mps - previous.linear_mps)
            dw = abs(twist.angular_radps - previous.angular_radps)
            assert dv <= limits.max_linear_accel_mps2 * 0.1 + 1e-9
            assert dw <= limits.max_angular_accel_radps2 * 0.1 + 1e-9
        previous = twist
