"""Differential-drive kinematics: wheel speeds, the exact pose update, and velocity limits.

Frames and units: poses live in the world (odometry) frame, x/y in metres, θ in radians
counter-clockwise from the world X axis; a :class:`~lcfusion.core.types.Twist` is body-frame
(linear m/s forward, angular rad/s counter-clockwise). ``W`` is the wheel separation in metres.

Sign convention: with V_l, V_r the left and right wheel rim speeds,

    v = (V_r + V_l) / 2,        ω = (V_r − V_l) / W.

The reference thesis writes ω = (V_l − V_r) / W, which turns the robot clockwise when the
right wheel is faster; that contradicts its own counter-clockwise θ. lcfusion uses the
REP 103 convention (ω > 0 turns left, i.e. the right wheel runs faster).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import NavigationError

__all__ = [
    "DiffDriveLimits",
    "body_twist",
    "clip_to_velocity_limits",
    "integrate_pose",
    "limit_twist",
    "wheel_speeds",
    "wrap_angle",
]


class DiffDriveLimits(BaseModel):
    """Geometry and limits of a differential-drive base; defaults are a Pioneer 3-DX.

    The defaults follow the Pioneer 3-DX datasheet and ARIA's parameter file: 0.33 m between
    the wheels' contact points, 1.2 m/s top wheel and forward speed, 300 °/s top turn rate,
    0.3 m/s² translational and 100 °/s² rotational acceleration.

    Attributes:
        wheel_separation_m: W, distance between the wheels' contact points, metres.
        max_wheel_speed_mps: largest |V_l|, |V_r|, m/s.
        max_linear_mps: largest |v|, m/s.
        max_angular_radps: largest |ω|, rad/s.
        max_linear_accel_mps2: largest |dv/dt|, m/s².
        max_angular_accel_radps2: largest |dω/dt|, rad/s².
        allow_reverse: whether v < 0 may be commanded (a forward-only laser cannot see behind).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    wheel_separation_m: float = Field(0.33, gt=0.0)
    max_wheel_speed_mps: float = Field(1.2, gt=0.0)
    max_linear_mps: float = Field(1.2, gt=0.0)
    max_angular_radps: float = Field(math.radians(300.0), gt=0.0)
    max_linear_accel_mps2: float = Field(0.3, gt=0.0)
    max_angular_accel_radps2: float = Field(math.radians(100.0), gt=0.0)
    allow_reverse: bool = False

    @model_validator(mode="after")
    def _linear_within_wheels(self) -> DiffDriveLimits:
        if self.max_linear_mps > self.max_wheel_speed_mps:
            msg = (
                f"max_linear_mps={self.max_linear_mps} exceeds max_wheel_speed_mps="
                f"{self.max_wheel_speed_mps}: straight driving is bounded by the wheels"
            )
            raise ValueError(msg)
        return self


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [−π, π), radians."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def wheel_speeds(command: Twist, wheel_separation_m: float) -> tuple[float, float]:
    """(V_l, V_r) rim speeds in m/s for a body twist: V_{l,r} = v ∓ ω·W/2."""
    half = 0.5 * wheel_separation_m * command.angular_radps
    return command.linear_mps - half, command.linear_mps + half


def body_twist(v_left_mps: float, v_right_mps: float, wheel_separation_m: float) -> Twist:
    """Body twist from wheel rim speeds: v = (V_r + V_l)/2, ω = (V_r − V_l)/W.

    The thesis writes ω = (V_l − V_r)/W; see the module docstring for why lcfusion does not.
    """
    if wheel_separation_m <= 0.0:
        raise NavigationError(f"wheel_separation_m must be positive, got {wheel_separation_m}")
    return Twist(0.5 * (v_right_mps + v_left_mps), (v_right_mps - v_left_mps) / wheel_separation_m)


def integrate_pose(pose: Pose2D, command: Twist, dt_s: float) -> Pose2D:
    """Exact pose after holding ``command`` for ``dt_s`` seconds (rotation about the ICC).

    With R = v/ω the robot turns about the instantaneous centre of curvature; the chord from
    the old to the new position has length 2R·sin(ωΔt/2) = vΔt·sinc(ωΔt/2) and direction
    θ + ωΔt/2. Writing the update through sinc avoids R = v/ω, so the straight-line limit
    (ω → 0, chord → vΔt along θ) is exact and never divides by zero. θ is wrapped to [−π, π).
    """
    dtheta = command.angular_radps * dt_s
    half = 0.5 * dtheta
    # np.sinc(x) = sin(πx)/(πx), so sin(half)/half = np.sinc(half/π), equal to 1 at half = 0.
    chord = command.linear_mps * dt_s * float(np.sinc(half / math.pi))
    heading = pose.theta_rad + half
    return Pose2D(
        pose.x_m + chord * math.cos(heading),
        pose.y_m + chord * math.sin(heading),
        wrap_angle(pose.theta_rad + dtheta),
    )


def clip_to_velocity_limits(command: Twist, limits: DiffDriveLimits) -> Twist:
    """Scale ``command`` into the velocity and wheel-speed limits, keeping its curvature.

    v and ω are scaled by one common factor (the path's radius of curvature is kept), the
    largest that satisfies |v| ≤ v_max, |ω| ≤ ω_max and |V_l|, |V_r| ≤ V_wheel. Without
    ``allow_reverse`` a negative v becomes 0 first. Non-finite inputs raise.
    """
    v = command.linear_mps
    w = command.angular_radps
    if not (math.isfinite(v) and math.isfinite(w)):
        raise NavigationError(f"velocity command must be finite, got v={v}, omega={w}")
    if v < 0.0 and not limits.allow_reverse:
        v = 0.0
    wheel = abs(v) + 0.5 * limits.wheel_separation_m * abs(w)
    scale = 1.0
    if abs(v) > limits.max_linear_mps:
        scale = min(scale, limits.max_linear_mps / abs(v))
    if abs(w) > limits.max_angular_radps:
        scale = min(scale, limits.max_angular_radps / abs(w))
    if wheel > limits.max_wheel_speed_mps:
        scale = min(scale, limits.max_wheel_speed_mps / wheel)
    return Twist(v * scale, w * scale)


def limit_twist(command: Twist, previous: Twist, dt_s: float, limits: DiffDriveLimits) -> Twist:
    """The command to send after ``previous`` when ``command`` is wanted, within all limits.

    First the wanted command is clipped to the velocity and wheel limits
    (:func:`clip_to_velocity_limits`); then the step from ``previous`` towards it is
    shortened, both components by one factor, so that |Δv| ≤ a·dt and |Δω| ≤ α·dt. When
    ``previous`` is itself within the velocity limits the result is a convex combination of
    two feasible twists, hence feasible: no limit is ever exceeded.
    """
    if dt_s <= 0.0 or not math.isfinite(dt_s):
        raise NavigationError(f"dt_s must be positive and finite, got {dt_s}")
    target = clip_to_velocity_limits(command, limits)
    dv = target.linear_mps - previous.linear_mps
    dw = target.angular_radps - previous.angular_radps
    step = 1.0
    max_dv = limits.max_linear_accel_mps2 * dt_s
    max_dw = limits.max_angular_accel_radps2 * dt_s
    if abs(dv) > max_dv:
        step = min(step, max_dv / abs(dv))
    if abs(dw) > max_dw:
        step = min(step, max_dw / abs(dw))
    return Twist(previous.linear_mps + step * dv, previous.angular_radps + step * dw)
