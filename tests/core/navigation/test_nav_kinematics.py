"""Differential-drive kinematics: closed-form arcs, wheel-speed signs, limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from lcfusion.core.navigation.kinematics import (
    DiffDriveLimits,
    body_twist,
    clip_to_velocity_limits,
    integrate_pose,
    limit_twist,
    wheel_speeds,
    wrap_angle,
)
from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import NavigationError

LIMITS = DiffDriveLimits()
finite = st.floats(-5.0, 5.0, allow_nan=False)


def test_faster_right_wheel_turns_counter_clockwise() -> None:
    twist = body_twist(0.2, 0.4, 0.33)
    assert twist.linear_mps == pytest.approx(0.3)
    assert twist.angular_radps == pytest.approx(0.2 / 0.33)
    assert twist.angular_radps > 0.0


def test_wheel_speeds_invert_body_twist() -> None:
    v_left, v_right = wheel_speeds(Twist(0.5, 1.2), 0.4)
    assert (v_left, v_right) == pytest.approx((0.5 - 0.24, 0.5 + 0.24))
    back = body_twist(v_left, v_right, 0.4)
    assert (back.linear_mps, back.angular_radps) == pytest.approx((0.5, 1.2))


def test_body_twist_rejects_non_positive_separation() -> None:
    with pytest.raises(NavigationError, match="wheel_separation_m must be positive, got 0"):
        body_twist(0.1, 0.2, 0.0)


def test_pose_update_follows_the_closed_form_arc() -> None:
    # v = 1 m/s, ω = 0.5 rad/s: radius 2 m about the ICC (0, 2); after 2 s θ = 1 rad
    pose = integrate_pose(Pose2D(0.0, 0.0, 0.0), Twist(1.0, 0.5), 2.0)
    assert pose.x_m == pytest.approx(2.0 * math.sin(1.0))
    assert pose.y_m == pytest.approx(2.0 * (1.0 - math.cos(1.0)))
    assert pose.theta_rad == pytest.approx(1.0)


def test_pose_update_stays_on_the_circle_about_the_icc() -> None:
    start = Pose2D(1.0, -2.0, 0.7)
    v, w = 0.6, -0.9
    radius = v / w
    icc = (start.x_m - radius * math.sin(start.theta_rad), start.y_m + radius * math.cos(0.7))
    for dt in (0.1, 1.0, 3.0, 10.0):
        pose = integrate_pose(start, Twist(v, w), dt)
        assert math.hypot(pose.x_m - icc[0], pose.y_m - icc[1]) == pytest.approx(abs(radius))
        assert pose.theta_rad == pytest.approx(wrap_angle(0.7 + w * dt))


def test_straight_line_limit_needs_no_division() -> None:
    straight = integrate_pose(Pose2D(0.0, 0.0, math.pi / 2), Twist(0.5, 0.0), 4.0)
    assert (straight.x_m, straight.y_m) == pytest.approx((0.0, 2.0), abs=1e-12)
    nearly = integrate_pose(Pose2D(0.0, 0.0, math.pi / 2), Twist(0.5, 1e-12), 4.0)
    assert (nearly.x_m, nearly.y_m) == pytest.approx((0.0, 2.0), abs=1e-9)


def test_full_turn_returns_to_the_start() -> None:
    pose = integrate_pose(Pose2D(3.0, 4.0, 0.2), Twist(0.7, 2 * math.pi / 5.0), 5.0)
    assert (pose.x_m, pose.y_m, pose.theta_rad) == pytest.approx((3.0, 4.0, 0.2), abs=1e-9)


@given(v=finite, w=finite, n=st.integers(1, 30))
def test_sub_stepping_a_constant_twist_changes_nothing(v: float, w: float, n: int) -> None:
    one = integrate_pose(Pose2D(0.0, 0.0, 0.3), Twist(v, w), 1.5)
    many = Pose2D(0.0, 0.0, 0.3)
    for _ in range(n):
        many = integrate_pose(many, Twist(v, w), 1.5 / n)
    assert (many.x_m, many.y_m) == pytest.approx((one.x_m, one.y_m), abs=1e-9)
    assert wrap_angle(many.theta_rad - one.theta_rad) == pytest.approx(0.0, abs=1e-9)


def _within(twist: Twist, limits: DiffDriveLimits, tol: float = 1e-9) -> bool:
    v_left, v_right = wheel_speeds(twist, limits.wheel_separation_m)
    return (
        abs(twist.linear_mps) <= limits.max_linear_mps + tol
        and abs(twist.angular_radps) <= limits.max_angular_radps + tol
        and max(abs(v_left), abs(v_right)) <= limits.max_wheel_speed_mps + tol
        and (limits.allow_reverse or twist.linear_mps >= -tol)
    )


@settings(max_examples=300)
@given(
    v=st.floats(-10, 10),
    w=st.floats(-20, 20),
    pv=st.floats(-3, 3),
    pw=st.floats(-10, 10),
    dt=st.floats(0.001, 1.0),
    reverse=st.booleans(),
)
def test_limited_twist_never_exceeds_any_limit(
    v: float, w: float, pv: float, pw: float, dt: float, reverse: bool
) -> None:
    limits = DiffDriveLimits(allow_reverse=reverse)
    previous = clip_to_velocity_limits(Twist(pv, pw), limits)
    out = limit_twist(Twist(v, w), previous, dt, limits)
    assert _within(out, limits)
    assert abs(out.linear_mps - previous.linear_mps) <= limits.max_linear_accel_mps2 * dt + 1e-9
    assert (
        abs(out.angular_radps - previous.angular_radps)
        <= limits.max_angular_accel_radps2 * dt + 1e-9
    )


def test_velocity_clip_keeps_the_curvature() -> None:
    wanted = Twist(2.0, 4.0)
    clipped = clip_to_velocity_limits(wanted, LIMITS)
    assert clipped.angular_radps / clipped.linear_mps == pytest.approx(2.0)
    v_left, v_right = wheel_speeds(clipped, LIMITS.wheel_separation_m)
    assert max(abs(v_left), abs(v_right)) == pytest.approx(LIMITS.max_wheel_speed_mps)


def test_forward_only_base_does_not_reverse() -> None:
    assert clip_to_velocity_limits(Twist(-0.5, 0.3), LIMITS).linear_mps == 0.0


def test_non_finite_command_and_bad_period_raise() -> None:
    with pytest.raises(NavigationError, match=r"must be finite, got v=nan"):
        clip_to_velocity_limits(Twist(math.nan, 0.0), LIMITS)
    with pytest.raises(NavigationError, match=r"dt_s must be positive and finite, got 0\.0"):
        limit_twist(Twist(), Twist(), 0.0, LIMITS)


def test_linear_limit_above_wheel_limit_is_rejected() -> None:
    with pytest.raises(ValidationError, match="exceeds max_wheel_speed_mps"):
        DiffDriveLimits(max_linear_mps=2.0, max_wheel_speed_mps=1.0)
