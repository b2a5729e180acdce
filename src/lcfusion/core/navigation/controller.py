"""The navigation controller: potential field, P-controller switch, and the safety layers.

One :meth:`NavigationController.step` per control period turns the newest scan and the
odometry pose into a velocity command. The modes, in the order they are decided:

1. ``watchdog`` — the scan or the odometry is missing or older than its timeout: stop.
2. ``rotate_to_goal`` / ``goal_reached`` — within the position tolerance (latched, with a
   release distance, so noise at the boundary cannot toggle it): turn to the goal yaw, stop.
3. ``escape`` — the progress checker found a stall (less than X m in T s, as Nav2's
   ``SimpleProgressChecker``; or no gain towards the goal): follow the blocking obstacle's
   boundary until the robot is closer to the goal than where the stall began.
4. ``potential`` / ``p_control`` — the potential field while an obstacle is within
   D_threshold; the higher-gain P-controller on distance and heading once nothing is within
   D_threshold + hysteresis (the gap between the two thresholds stops chattering). With the
   map planner on (lcfusion's default), both steer to the subgoal on the global path
   (:mod:`~lcfusion.core.navigation.map_planner`) instead of straight at the goal; while it
   has no path the robot stops (``wait_for_path``), and once none exists for its timeout the
   mode is ``no_path`` (the mission ends: the goal cannot be reached).
5. ``guard`` — the command's arc, swept by the robot's disc, is checked against the scan:
   v is capped so the robot can brake before the first contact, and when the free distance
   is below the safety distance the robot stops and turns in place (a disc turning in place
   cannot hit anything).

Finally the command is ramped within the acceleration limits and clipped to the velocity
and wheel limits (:func:`~lcfusion.core.navigation.kinematics.limit_twist`); stops are
immediate (the base's own braking applies).

Frames: poses are world (odometry) frame, scans laser frame, forces robot frame.

One concern, the navigation controller (mode switch, escape, guard, watchdog), so the module
is longer than most.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.navigation.kinematics import (
    DiffDriveLimits,
    clip_to_velocity_limits,
    limit_twist,
    wrap_angle,
)
from lcfusion.core.navigation.map_planner import (
    Guidance,
    GuidanceStatus,
    MapPlanner,
    PlannerConfig,
)
from lcfusion.core.navigation.potential import (
    ObstacleModel,
    PotentialConfig,
    attractive_force,
    force_to_twist,
    obstacle_points,
    repulsive_force,
    scan_points_robot,
    select_heading,
)
from lcfusion.core.types import FloatArray, LaserScan, Pose2D, Twist
from lcfusion.errors import NavigationError

__all__ = [
    "CONTROLLERS",
    "ControlOutput",
    "ControllerConfig",
    "ControllerName",
    "EscapeConfig",
    "GoalConfig",
    "GuardConfig",
    "Mode",
    "NavigationController",
    "PControlConfig",
    "ProgressConfig",
    "SwitchConfig",
    "WatchdogConfig",
    "arc_free_distance",
]

_FROZEN = ConfigDict(frozen=True, extra="forbid")
#: A controller's name, for :meth:`ControllerConfig.preset`, settings and command lines.
ControllerName = Literal["lcfusion", "lcfusion-reactive", "thesis"]
#: Every controller's name.
CONTROLLERS: tuple[ControllerName, ...] = get_args(ControllerName)


class Mode(str, Enum):
    """What the controller is doing in a step (logged with the trajectory)."""

    IDLE = "idle"
    WATCHDOG = "watchdog"
    POTENTIAL = "potential"
    P_CONTROL = "p_control"
    ESCAPE = "escape"
    NARROW = "narrow"
    WAIT_FOR_PATH = "wait_for_path"
    NO_PATH = "no_path"
    GUARD = "guard"
    ROTATE_TO_GOAL = "rotate_to_goal"
    GOAL_REACHED = "goal_reached"


class SwitchConfig(BaseModel):
    """The potential-field ↔ P-controller switch.

    Attributes:
        d_threshold_m: D_threshold; an obstacle closer than this selects the potential
            field, metres.
        hysteresis_m: the P-controller is selected only once nothing is within
            D_threshold + hysteresis, metres (0 reproduces the thesis' bare threshold).
    """

    model_config = _FROZEN

    d_threshold_m: float = Field(default=1.0, gt=0.0)
    hysteresis_m: float = Field(default=0.25, ge=0.0)


class PControlConfig(BaseModel):
    """The P-controller used when no obstacle is near: v = k_d·ρ, ω = k_h·α.

    Attributes:
        k_distance: gain on the distance to the goal ρ, 1/s.
        k_heading: gain on the heading error α to the goal, 1/s.
        max_linear_mps: clip of v, m/s.
        max_angular_radps: clip of |ω|, rad/s.
        heading_scaling: multiply v by max(0, cos α) (turn first when the goal is behind).
    """

    model_config = _FROZEN

    k_distance: float = Field(default=0.8, gt=0.0)
    k_heading: float = Field(default=2.0, gt=0.0)
    max_linear_mps: float = Field(default=0.8, gt=0.0)
    max_angular_radps: float = Field(default=1.5, gt=0.0)
    heading_scaling: bool = True


class GoalConfig(BaseModel):
    """Goal tolerances and the final rotation to the goal yaw.

    Attributes:
        xy_tolerance_m: position tolerance, metres.
        yaw_tolerance_rad: yaw tolerance, radians.
        release_m: once within tolerance, the goal stays reached until the robot is farther
            than tolerance + this (latching, as Nav2's ``stateful`` goal checker), metres.
        rotate_to_yaw: turn in place to the goal yaw once in position.
        k_yaw: ω = k_yaw·(θ_goal − θ), 1/s.
        max_angular_radps: clip of |ω| while rotating, rad/s.
    """

    model_config = _FROZEN

    xy_tolerance_m: float = Field(default=0.15, gt=0.0)
    yaw_tolerance_rad: float = Field(default=math.radians(5.0), gt=0.0)
    release_m: float = Field(default=0.25, ge=0.0)
    rotate_to_yaw: bool = True
    k_yaw: float = Field(default=1.5, gt=0.0)
    max_angular_radps: float = Field(default=1.0, gt=0.0)


class ProgressConfig(BaseModel):
    """Stall detection.

    Attributes:
        enabled: whether stalls trigger the escape behaviour.
        required_movement_m: the robot must move at least this far … (Nav2 default 0.5 m)
        movement_time_s: … within this time, seconds (Nav2 default 10 s).
        goal_progress_m: the best distance to the goal must shrink by this …, metres
        goal_progress_time_s: … within this time, seconds (catches oscillation that moves
            the robot without bringing it closer).
    """

    model_config = _FROZEN

    enabled: bool = True
    required_movement_m: float = Field(default=0.5, gt=0.0)
    movement_time_s: float = Field(default=10.0, gt=0.0)
    goal_progress_m: float = Field(default=0.5, gt=0.0)
    goal_progress_time_s: float = Field(default=20.0, gt=0.0)


class EscapeConfig(BaseModel):
    """Boundary following out of a local minimum (a Bug-style escape).

    The robot keeps the nearest return at ``wall_distance_m`` clearance on one side and
    drives along its tangent. It leaves once it is ``leave_margin_m`` closer to the goal
    than where the stall began and the straight line to the goal is free for
    ``leave_free_m``, or after ``max_duration_s`` (then the next escape takes the other side).

    Attributes:
        enabled: whether the escape runs after a stall.
        wall_distance_m: clearance kept to the followed boundary, metres.
        k_wall: steering gain on the clearance error, 1/m.
        speed_mps: forward speed while following, m/s.
        k_angular: ω = k_angular·α, 1/s.
        max_angular_radps: clip of |ω|, rad/s.
        min_duration_s: follow at least this long, seconds.
        max_duration_s: give up after this long, seconds.
        leave_margin_m: required gain towards the goal before leaving, metres.
        leave_free_m: free length of the straight line to the goal needed to leave, metres.
    """

    model_config = _FROZEN

    enabled: bool = True
    wall_distance_m: float = Field(default=0.35, gt=0.0)
    k_wall: float = Field(default=3.0, ge=0.0)
    speed_mps: float = Field(default=0.4, gt=0.0)
    k_angular: float = Field(default=2.0, gt=0.0)
    max_angular_radps: float = Field(default=1.5, gt=0.0)
    min_duration_s: float = Field(default=2.0, ge=0.0)
    max_duration_s: float = Field(default=10.0, gt=0.0)
    leave_margin_m: float = Field(default=0.3, ge=0.0)
    leave_free_m: float = Field(default=1.5, gt=0.0)


class GuardConfig(BaseModel):
    """The collision guard on the command's swept arc.

    Attributes:
        enabled: whether the guard runs.
        safety_distance_m: below this free arc length the robot stops and turns, metres.
        margin_m: extra clearance added to the robot's radius for the sweep, metres (0: the
            radius is already that of the disc around the footprint).
        horizon_m: length of arc checked, metres.
        turn_radps: turn rate while the guard holds the robot, rad/s.
        release_m: the guard lets go once the straight path ahead is free for
            safety + this, metres.
    """

    model_config = _FROZEN

    enabled: bool = True
    safety_distance_m: float = Field(default=0.1, ge=0.0)
    margin_m: float = Field(default=0.0, ge=0.0)
    horizon_m: float = Field(default=1.5, gt=0.0)
    turn_radps: float = Field(default=0.8, gt=0.0)
    release_m: float = Field(default=0.2, ge=0.0)


class WatchdogConfig(BaseModel):
    """Stop when the sensors go stale.

    Attributes:
        enabled: whether stale data stops the robot (missing data always does).
        scan_timeout_s: largest accepted age of the newest scan, seconds.
        odom_timeout_s: largest accepted age of the newest odometry pose, seconds.
    """

    model_config = _FROZEN

    enabled: bool = True
    scan_timeout_s: float = Field(default=0.5, gt=0.0)
    odom_timeout_s: float = Field(default=0.5, gt=0.0)


class ControllerConfig(BaseModel):
    """Every parameter of the navigation controller; the defaults are lcfusion's controller.

    :meth:`thesis` returns the reference thesis' controller exactly as described: three
    sectors, raw ranges, the bare D_threshold switch, and none of the safety layers.
    :meth:`reactive` is lcfusion's controller without the map planner and with the escape
    (boundary following) after a stall: its default before the planner came, kept for
    comparison.
    """

    model_config = _FROZEN

    potential: PotentialConfig = PotentialConfig(
        obstacle_model=ObstacleModel.CLUSTERS,
        subtract_robot_radius=True,
        heading_scaling=True,
        gap_steering=True,
        gap_block_weight=math.pi,
        attractive_cap=1.0,
        k_repulsive=0.05,
        influence_m=0.8,
        k_linear=0.8,
        k_angular=2.0,
    )
    switch: SwitchConfig = SwitchConfig()
    p_control: PControlConfig = PControlConfig()
    goal: GoalConfig = GoalConfig()
    progress: ProgressConfig = ProgressConfig()
    # the map planner's recovery (a stall blocks the path ahead) replaces the escape
    escape: EscapeConfig = EscapeConfig(enabled=False)
    guard: GuardConfig = GuardConfig()
    watchdog: WatchdogConfig = WatchdogConfig()
    planner: PlannerConfig = PlannerConfig()
    limits: DiffDriveLimits = DiffDriveLimits()
    control_period_s: float = Field(default=0.1, gt=0.0)

    @classmethod
    def preset(cls, name: str, limits: DiffDriveLimits | None = None) -> ControllerConfig:
        """A controller by its name, for a base's ``limits`` (default: a Pioneer 3-DX's):
        ``"lcfusion"`` (the default), ``"lcfusion-reactive"`` (:meth:`reactive`) or
        ``"thesis"`` (:meth:`thesis`).

        Raises:
            NavigationError: for another name.
        """
        presets: dict[str, Callable[[DiffDriveLimits | None], ControllerConfig]] = {
            "lcfusion": lambda base: cls(limits=base if base is not None else DiffDriveLimits()),
            "lcfusion-reactive": cls.reactive,
            "thesis": cls.thesis,
        }
        if name not in presets:
            raise NavigationError(f"unknown controller '{name}', expected one of {CONTROLLERS}")
        return presets[name](limits)

    @classmethod
    def reactive(cls, limits: DiffDriveLimits | None = None) -> ControllerConfig:
        """lcfusion's controller without the map planner: the field steers at the goal."""
        return cls(
            planner=PlannerConfig(enabled=False),
            escape=EscapeConfig(),
            limits=limits if limits is not None else DiffDriveLimits(),
        )

    @classmethod
    def thesis(
        cls, limits: DiffDriveLimits | None = None, robot_radius_m: float = 0.30
    ) -> ControllerConfig:
        """The thesis' controller: 3-sector field, bare switch, no progress/escape/guard."""
        return cls(
            potential=PotentialConfig(
                obstacle_model=ObstacleModel.SECTORS,
                n_sectors=3,
                robot_radius_m=robot_radius_m,
                subtract_robot_radius=False,
                heading_scaling=False,
                attractive_cap=None,
                k_attractive=0.5,
                k_repulsive=1.0,
                influence_m=1.5,
            ),
            switch=SwitchConfig(hysteresis_m=0.0),
            p_control=PControlConfig(heading_scaling=False),
            progress=ProgressConfig(enabled=False),
            escape=EscapeConfig(enabled=False),
            guard=GuardConfig(enabled=False),
            watchdog=WatchdogConfig(enabled=False),
            planner=PlannerConfig(enabled=False),
            limits=limits if limits is not None else DiffDriveLimits(),
        )


@dataclass(frozen=True)
class ControlOutput:
    """One step's result.

    Attributes:
        twist: the command to send (within all limits).
        mode: the mode that produced it.
        min_range_m: the closest valid return (robot centre to point), metres; inf if none.
        distance_to_goal_m: metres; NaN without a goal or a pose.
        force: the robot-frame potential-field force (2,), or ``None`` outside ``potential``.
    """

    twist: Twist
    mode: Mode
    min_range_m: float = math.inf
    distance_to_goal_m: float = math.nan
    force: FloatArray | None = None


def arc_free_distance(
    points_m: FloatArray,
    command: Twist,
    radius_m: float,
    horizon_m: float,
    n_samples: int = 16,
) -> float:
    """How far (metres of travel) the disc can follow ``command``'s arc before contact.

    The arc from the robot's centre (robot frame, X forward) is sampled every
    ``horizon_m / n_samples`` metres; the first sample whose centre is within ``radius_m`` of
    any point (M, 2) gives the free distance (the previous sample's arc length). Returns
    ``horizon_m`` when the whole arc is free, 0 when the robot already touches a point.
    """
    if points_m.shape[0] == 0:
        return horizon_m
    direction = 1.0 if command.linear_mps >= 0.0 else -1.0
    s = np.linspace(0.0, horizon_m, n_samples + 1)
    v = abs(command.linear_mps)
    curvature = command.angular_radps / v if v > 1e-9 else 0.0
    phi = curvature * s
    # chord form of the arc (sinc avoids dividing by the curvature on straight lines)
    chord = s * np.sinc(0.5 * phi / math.pi)
    cx = direction * chord * np.cos(0.5 * phi)
    cy = chord * np.sin(0.5 * phi)
    near = np.hypot(points_m[:, 0], points_m[:, 1]) < horizon_m + radius_m
    pts = points_m[near]
    if pts.shape[0] == 0:
        return horizon_m
    d2 = (pts[None, :, 0] - cx[:, None]) ** 2 + (pts[None, :, 1] - cy[:, None]) ** 2
    hit = np.flatnonzero(d2.min(axis=1) < radius_m * radius_m)
    if hit.size == 0:
        return horizon_m
    first = int(hit[0])
    return 0.0 if first == 0 else float(s[first - 1])


@dataclass
class _State:
    goal: Pose2D | None = None
    mode: Mode = Mode.IDLE
    goal_latched: bool = False
    previous: Twist = field(default_factory=Twist)
    last_step_s: float | None = None
    anchor_pose: Pose2D | None = None
    anchor_s: float = 0.0
    best_goal_distance_m: float = math.inf
    best_goal_s: float = 0.0
    escape_start_s: float = 0.0
    escape_start_distance_m: float = math.inf
    escape_side: float = 1.0
    next_escape_side: float | None = None
    guard_turn: float = 0.0
    stalls: int = 0
    use_p: bool = False
    escaping: bool = False
    heading_world: float | None = None
    planner: MapPlanner | None = None


class NavigationController:
    """Stateful controller: call :meth:`set_goal`, then :meth:`step` once per period.

    Args:
        config: all parameters; ``ControllerConfig()`` is lcfusion's controller,
            ``ControllerConfig.thesis()`` the thesis' one.
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.config = config if config is not None else ControllerConfig()
        self._state = _State()

    @property
    def goal(self) -> Pose2D | None:
        """The current goal pose (world frame), or ``None``."""
        return self._state.goal

    @property
    def mode(self) -> Mode:
        """The mode of the last step."""
        return self._state.mode

    @property
    def planner(self) -> MapPlanner | None:
        """The map planner of the current goal (its grid and path), once the first step with
        a pose has built it; ``None`` when planning is off."""
        return self._state.planner

    @property
    def stalls(self) -> int:
        """How many stalls the progress checker has detected since the goal was set."""
        return self._state.stalls

    def set_goal(self, goal: Pose2D) -> None:
        """Start navigating to ``goal`` (world frame); resets the progress checker."""
        for name, value in (("x_m", goal.x_m), ("y_m", goal.y_m), ("theta_rad", goal.theta_rad)):
            if not math.isfinite(value):
                raise NavigationError(f"goal {name} must be finite, got {value}")
        previous = self._state.previous
        self._state = _State(goal=goal, previous=previous)

    def pause(self) -> None:
        """Note that the robot was held still on purpose (a dwell): the next step restarts
        the progress checker and ramps up from rest."""
        self._state.anchor_pose = None
        self._state.best_goal_distance_m = math.inf
        self._state.previous = Twist()
        self._state.last_step_s = None

    def step(
        self,
        now_s: float,
        scan: LaserScan | None,
        pose: Pose2D | None,
        pose_stamp_s: float | None = None,
    ) -> ControlOutput:
        """The command for this control period.

        Args:
            now_s: current time on the mission's clock, seconds.
            scan: the newest scan (its ``stamp_s`` is checked by the watchdog).
            pose: the newest odometry pose, world frame.
            pose_stamp_s: the pose's time, seconds; ``None`` means "now".
        """
        cfg = self.config
        st = self._state
        dt = cfg.control_period_s if st.last_step_s is None else now_s - st.last_step_s
        st.last_step_s = now_s
        if scan is None or pose is None or self._stale(now_s, scan, pose_stamp_s):
            return self._stop(Mode.WATCHDOG)
        if st.goal is None:
            return self._stop(Mode.IDLE)
        goal = st.goal
        points, _, _ = scan_points_robot(scan, cfg.potential.laser_offset_x_m)
        ranges = np.hypot(points[:, 0], points[:, 1])
        min_range = _nearest(ranges)
        dx, dy = goal.x_m - pose.x_m, goal.y_m - pose.y_m
        distance = math.hypot(dx, dy)
        cos_t, sin_t = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        goal_robot = np.array([cos_t * dx + sin_t * dy, -sin_t * dx + cos_t * dy])

        tol = cfg.goal.xy_tolerance_m
        if distance < tol or (st.goal_latched and distance < tol + cfg.goal.release_m):
            st.goal_latched = True
            self._reset_progress(now_s, pose, distance)
            yaw_error = wrap_angle(goal.theta_rad - pose.theta_rad)
            if cfg.goal.rotate_to_yaw and abs(yaw_error) > cfg.goal.yaw_tolerance_rad:
                w = _clip(cfg.goal.k_yaw * yaw_error, cfg.goal.max_angular_radps)
                return self._emit(Twist(0.0, w), Mode.ROTATE_TO_GOAL, dt, min_range, distance)
            return self._stop(Mode.GOAL_REACHED, min_range, distance)
        st.goal_latched = False

        narrow = False
        if cfg.planner.enabled:
            guidance = self._guidance(now_s, scan, pose, goal)
            if guidance.status is not GuidanceStatus.FOLLOW:
                waiting = guidance.status is GuidanceStatus.WAITING
                return self._stop(
                    Mode.WAIT_FOR_PATH if waiting else Mode.NO_PATH, min_range, distance
                )
            goal_robot = _towards(pose, guidance.subgoal_xy, guidance.remaining_m, goal_robot)
            narrow = guidance.narrow

        if self._stalled(now_s, pose, distance):
            st.stalls += 1
            if st.planner is not None:
                st.planner.block_ahead()
            if cfg.escape.enabled:
                self._start_escape(now_s, points, goal_robot, distance)
        command, mode, force = self._command(
            now_s, scan, pose, points, ranges, goal_robot, distance, narrow
        )
        ramp = True
        if cfg.guard.enabled:
            # the guard checks what will really be sent: the ramped command, whose curvature
            # differs from the wanted one's; its corrections brake harder than the ramp allows
            ramped = self._ramp(command, dt)
            safe, guarded = self._guard(points, ramped)
            if guarded:
                mode = mode if mode is Mode.ESCAPE else Mode.GUARD
                command, ramp = safe, False
            else:
                command = ramped
        return self._emit(command, mode, dt, min_range, distance, force, ramp=ramp)

    def _command(
        self,
        now_s: float,
        scan: LaserScan,
        pose: Pose2D,
        points: FloatArray,
        ranges: FloatArray,
        goal_robot: FloatArray,
        distance: float,
        narrow: bool,
    ) -> tuple[Twist, Mode, FloatArray | None]:
        """The wanted command before the guard: escape, narrow passage, P-controller or field
        (with the field's force, for the log). ``ranges`` are the ``points``' distances from
        the robot's centre, metres."""
        if self._state.escaping and not self._leave_escape(now_s, points, goal_robot, distance):
            return self._follow_boundary(points, ranges), Mode.ESCAPE, None
        if narrow:
            return self._follow_narrow(goal_robot, points, scan), Mode.NARROW, None
        if self._use_p_control(_nearest(ranges)):
            return self._p_control(goal_robot, distance), Mode.P_CONTROL, None
        force = self._force(scan, goal_robot, points, pose)
        return force_to_twist(force, self.config.potential), Mode.POTENTIAL, force

    def _guidance(self, now_s: float, scan: LaserScan, pose: Pose2D, goal: Pose2D) -> Guidance:
        st = self._state
        if st.planner is None:
            st.planner = MapPlanner(
                self.config.planner,
                self.config.potential.robot_radius_m,
                self.config.potential.laser_offset_x_m,
            )
            st.planner.reset((goal.x_m, goal.y_m), pose)
        return st.planner.step(now_s, scan, pose)

    def _stale(self, now_s: float, scan: LaserScan, pose_stamp_s: float | None) -> bool:
        wd = self.config.watchdog
        if not wd.enabled:
            return False
        odom_age = 0.0 if pose_stamp_s is None else now_s - pose_stamp_s
        return now_s - scan.stamp_s > wd.scan_timeout_s or odom_age > wd.odom_timeout_s

    def _use_p_control(self, min_range_m: float) -> bool:
        """The switch with hysteresis: P above D + h, field below D, unchanged in between."""
        cfg = self.config
        clearance = min_range_m - (
            cfg.potential.robot_radius_m if cfg.potential.subtract_robot_radius else 0.0
        )
        st = self._state
        if clearance > cfg.switch.d_threshold_m + cfg.switch.hysteresis_m:
            st.use_p = True
        elif clearance < cfg.switch.d_threshold_m:
            st.use_p = False
        return st.use_p

    def _emit(
        self,
        command: Twist,
        mode: Mode,
        dt: float,
        min_range: float,
        distance: float,
        force: FloatArray | None = None,
        ramp: bool = True,
    ) -> ControlOutput:
        st = self._state
        twist = (
            self._ramp(command, dt)
            if ramp
            else clip_to_velocity_limits(command, self.config.limits)
        )
        st.previous = twist
        st.mode = mode
        return ControlOutput(twist, mode, min_range, distance, force)

    def _ramp(self, command: Twist, dt: float) -> Twist:
        limits = self.config.limits
        previous = clip_to_velocity_limits(self._state.previous, limits)
        return limit_twist(command, previous, dt, limits) if dt > 0.0 else previous

    def _stop(
        self, mode: Mode, min_range: float = math.inf, distance: float = math.nan
    ) -> ControlOutput:
        self._state.previous = Twist()
        self._state.mode = mode
        return ControlOutput(Twist(), mode, min_range, distance)

    def _force(
        self, scan: LaserScan, goal_robot: FloatArray, points: FloatArray, pose: Pose2D
    ) -> FloatArray:
        pot = self.config.potential
        st = self._state
        origin = np.zeros(2)
        obstacles, weights = obstacle_points(scan, pot)
        radius = pot.robot_radius_m if pot.subtract_robot_radius else 0.0
        attraction = attractive_force(origin, goal_robot, pot.k_attractive, pot.attractive_cap)
        heading = 0.0
        if pot.gap_steering:
            previous = (
                None if st.heading_world is None else wrap_angle(st.heading_world - pose.theta_rad)
            )
            heading = select_heading(
                points,
                math.atan2(float(goal_robot[1]), float(goal_robot[0])),
                pot.robot_radius_m + self.config.guard.margin_m,
                min(pot.gap_lookahead_m, float(np.hypot(*goal_robot))),
                (scan.angle_min_rad, scan.angle_max_rad),
                pot.gap_step_rad,
                previous,
                pot.gap_stickiness,
                pot.gap_block_weight,
            )
        repulsion = repulsive_force(
            origin, obstacles, pot.k_repulsive, pot.influence_m, radius, pot.min_distance_m, weights
        )
        if pot.gap_steering:
            st.heading_world = wrap_angle(heading + pose.theta_rad)
            magnitude = float(np.hypot(*attraction))
            unit = np.array([math.cos(heading), math.sin(heading)])
            # The chosen heading is free, so repulsion only centres the robot in its gap: its
            # component along the heading is dropped (that component is what cancels the
            # attraction in a local minimum) and the rest is capped at the attraction.
            lateral = repulsion - float(repulsion @ unit) * unit
            norm = float(np.hypot(*lateral))
            if norm > magnitude:
                lateral *= magnitude / norm
            return magnitude * unit + lateral
        return attraction + repulsion

    def _p_control(self, goal_robot: FloatArray, distance: float) -> Twist:
        p = self.config.p_control
        alpha = math.atan2(float(goal_robot[1]), float(goal_robot[0]))
        v = min(p.k_distance * distance, p.max_linear_mps)
        if p.heading_scaling:
            v *= max(0.0, math.cos(alpha))
        return Twist(v, _clip(p.k_heading * alpha, p.max_angular_radps))

    def _follow_narrow(
        self, subgoal_robot: FloatArray, points: FloatArray, scan: LaserScan
    ) -> Twist:
        """Through a narrow passage: along the free heading of the scan nearest the subgoal's
        bearing (the map places the gap, the scan centres the robot in it to the centimetre
        where odometry drift or range noise have shifted the map), turning in place first."""
        planner = self.config.planner
        p = self.config.p_control
        bearing = math.atan2(float(subgoal_robot[1]), float(subgoal_robot[0]))
        alpha = select_heading(
            points,
            bearing,
            self.config.potential.robot_radius_m,
            min(planner.narrow_ahead_m, float(np.hypot(*subgoal_robot))),
            (scan.angle_min_rad, scan.angle_max_rad),
            math.radians(2.0),
            None,
            0.0,
            math.pi,
        )
        w = _clip(p.k_heading * alpha, p.max_angular_radps)
        if abs(alpha) > planner.narrow_turn_rad:
            return Twist(0.0, w)
        return Twist(planner.narrow_speed_mps * math.cos(alpha), w)

    def _reset_progress(self, now_s: float, pose: Pose2D, distance: float) -> None:
        st = self._state
        st.anchor_pose, st.anchor_s = pose, now_s
        st.best_goal_distance_m, st.best_goal_s = distance, now_s

    def _stalled(self, now_s: float, pose: Pose2D, distance: float) -> bool:
        cfg = self.config.progress
        st = self._state
        recovers = self.config.escape.enabled or self.config.planner.enabled
        if not (cfg.enabled and recovers) or st.escaping:
            return False
        if st.anchor_pose is None:
            self._reset_progress(now_s, pose, distance)
            return False
        moved = math.hypot(pose.x_m - st.anchor_pose.x_m, pose.y_m - st.anchor_pose.y_m)
        if moved >= cfg.required_movement_m:
            st.anchor_pose, st.anchor_s = pose, now_s
        if distance <= st.best_goal_distance_m - cfg.goal_progress_m:
            st.best_goal_distance_m, st.best_goal_s = distance, now_s
        stalled = (now_s - st.anchor_s > cfg.movement_time_s) or (
            now_s - st.best_goal_s > cfg.goal_progress_time_s
        )
        if stalled:
            self._reset_progress(now_s, pose, distance)
        return stalled

    def _start_escape(
        self, now_s: float, points: FloatArray, goal_robot: FloatArray, distance: float
    ) -> None:
        st = self._state
        st.escaping = True
        st.escape_start_s = now_s
        st.escape_start_distance_m = distance
        if st.next_escape_side is not None:
            st.escape_side = st.next_escape_side
            st.next_escape_side = None
            return
        if points.shape[0] == 0:
            st.escape_side = 1.0
            return
        nearest = points[int(np.argmin(np.hypot(points[:, 0], points[:, 1])))]
        normal = nearest / max(float(np.hypot(*nearest)), 1e-9)
        tangent_left = np.array([-normal[1], normal[0]])
        st.escape_side = 1.0 if float(tangent_left @ goal_robot) >= 0.0 else -1.0

    def _leave_escape(
        self, now_s: float, points: FloatArray, goal_robot: FloatArray, distance: float
    ) -> bool:
        st = self._state
        esc = self.config.escape
        if not st.escaping:
            return True
        elapsed = now_s - st.escape_start_s
        if elapsed > esc.max_duration_s:
            st.next_escape_side = -st.escape_side
            st.escaping = False
            return True
        if elapsed < esc.min_duration_s:
            return False
        if distance > st.escape_start_distance_m - esc.leave_margin_m:
            return False
        heading = math.atan2(float(goal_robot[1]), float(goal_robot[0]))
        probe = Twist(1.0, 0.0)
        rotated = _rotate(points, -heading)
        free = arc_free_distance(
            rotated, probe, self.config.potential.robot_radius_m, esc.leave_free_m
        )
        if free >= min(esc.leave_free_m, distance):
            st.escaping = False
            return True
        return False

    def _follow_boundary(self, points: FloatArray, ranges: FloatArray) -> Twist:
        esc = self.config.escape
        st = self._state
        if points.shape[0] == 0:
            return Twist(esc.speed_mps, 0.0)
        i = int(np.argmin(ranges))
        normal = points[i] / max(float(ranges[i]), 1e-9)  # towards the obstacle
        clearance = float(ranges[i]) - self.config.potential.robot_radius_m
        # side +1: obstacle on the right, travel along the left-turning tangent
        tangent = st.escape_side * np.array([-normal[1], normal[0]])
        pull = max(-1.0, min(1.0, esc.k_wall * (clearance - esc.wall_distance_m)))
        direction = tangent + pull * normal
        alpha = math.atan2(float(direction[1]), float(direction[0]))
        v = esc.speed_mps * max(0.0, math.cos(alpha))
        return Twist(v, _clip(esc.k_angular * alpha, esc.max_angular_radps))

    def _guard(self, points: FloatArray, command: Twist) -> tuple[Twist, bool]:
        """(safe command, whether the guard changed it)."""
        guard = self.config.guard
        st = self._state
        radius = self.config.potential.robot_radius_m + guard.margin_m
        if st.guard_turn != 0.0:
            straight = arc_free_distance(points, Twist(1.0, 0.0), radius, guard.horizon_m)
            if straight < guard.safety_distance_m + guard.release_m:
                return Twist(0.0, st.guard_turn * guard.turn_radps), True
            st.guard_turn = 0.0
        if command.linear_mps <= 0.0:
            return command, False
        # check the arc only as far as the robot needs to brake (plus the safety distance):
        # a tight arc checked over the full horizon would be a circle blocked by anything
        accel = self.config.limits.max_linear_accel_mps2
        needed = min(
            guard.horizon_m,
            command.linear_mps**2 / (2.0 * accel) + guard.safety_distance_m + guard.release_m,
        )
        free = arc_free_distance(points, command, radius, needed)
        if free >= needed:
            return command, False
        if free < guard.safety_distance_m:
            return self._turn_away(points, command, radius), True
        # the fastest speed from which the base can still brake before the safety distance
        braking = math.sqrt(2.0 * accel * (free - guard.safety_distance_m))
        if command.linear_mps > braking:
            # scale both components: the checked arc (the curvature) stays the same
            scale = braking / command.linear_mps
            return Twist(braking, command.angular_radps * scale), True
        return command, False

    def _turn_away(self, points: FloatArray, command: Twist, radius: float) -> Twist:
        """Stop; turn as commanded when straight ahead is free, else to the freer side."""
        guard = self.config.guard
        straight = arc_free_distance(points, Twist(1.0, 0.0), radius, guard.horizon_m)
        if straight >= guard.safety_distance_m + guard.release_m:
            return Twist(0.0, command.angular_radps)
        self._state.guard_turn = self._freer_side(points)
        return Twist(0.0, self._state.guard_turn * guard.turn_radps)

    @staticmethod
    def _freer_side(points: FloatArray) -> float:
        if points.shape[0] == 0:
            return 1.0
        left = points[:, 1] > 0.0
        r = np.hypot(points[:, 0], points[:, 1])
        left_min = float(r[left].min()) if left.any() else math.inf
        right_min = float(r[~left].min()) if (~left).any() else math.inf
        return 1.0 if left_min >= right_min else -1.0


def _nearest(ranges: FloatArray) -> float:
    """The smallest of ``ranges``, metres; ``inf`` when there is none."""
    return float(ranges.min()) if ranges.size else math.inf


def _clip(value: float, bound: float) -> float:
    return max(-bound, min(bound, value))


def _towards(
    pose: Pose2D, target_xy: tuple[float, float], length_m: float, fallback: FloatArray
) -> FloatArray:
    """Robot-frame vector pointing at ``target_xy`` (world frame) with length ``length_m``.

    The field pulls along the path with the strength the goal itself would have at the
    path's remaining length. ``fallback`` (the goal's robot-frame vector) is returned when the
    target is the robot's own position.
    """
    dx, dy = target_xy[0] - pose.x_m, target_xy[1] - pose.y_m
    norm = math.hypot(dx, dy)
    if norm < 1e-6:
        return fallback
    cos_t, sin_t = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    scale = length_m / norm
    return np.array([(cos_t * dx + sin_t * dy) * scale, (-sin_t * dx + cos_t * dy) * scale])


def _rotate(points: FloatArray, angle_rad: float) -> FloatArray:
    """Points (M, 2) rotated by ``angle_rad`` about the origin (row vectors: p·Rᵀ)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.asarray(points @ np.array([[c, s], [-s, c]]), dtype=np.float64)
