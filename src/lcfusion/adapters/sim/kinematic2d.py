"""A lightweight 2D kinematic simulator: a disc robot, a planar laser, circles, boxes, walls.

It implements the :class:`~lcfusion.core.ports.SensorSource`,
:class:`~lcfusion.core.ports.RobotBase` and :class:`~lcfusion.core.ports.Clock` ports with
numpy only (no MuJoCo), fast enough for the 300-world BARN benchmark: the laser is a
vectorised ray cast (every beam against every circle and segment at once), the motion the
exact differential-drive update (:func:`~lcfusion.core.navigation.kinematics.integrate_pose`)
in small sub-steps, each checked for contact between the robot's disc and the obstacles.

Frames: world X/Y in metres, θ CCW from X; the laser sits ``offset_x_m`` ahead of the robot's
centre, aligned with it. Time is simulation time and only :meth:`Kinematic2DSim.sleep`
advances it. Frames carry the contact count and the true pose as ground truth; their
odometry pose is the true pose unless an :class:`OdometryDrift` is given. The laser may add
Gaussian range noise and drop beams (:class:`LaserSpec`); noise, dropped beams and the drift's
directions are drawn from the simulator's seed.

One concern, the 2D kinematic simulator (its world, laser and motion), so the module is
longer than most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.frames import SensorFrame
from lcfusion.core.navigation.kinematics import (
    DiffDriveLimits,
    clip_to_velocity_limits,
    integrate_pose,
)
from lcfusion.core.types import (
    FloatArray,
    IntArray,
    LaserScan,
    Pose2D,
    Twist,
)
from lcfusion.errors import SimulationError

__all__ = [
    "CONTACT_RELEASE_M",
    "Kinematic2DSim",
    "LabelledObject",
    "LaserSpec",
    "OdometryDrift",
    "World2D",
]

#: A contact ends once the robot's disc is this far clear of every obstacle, metres.
CONTACT_RELEASE_M = 0.05


@dataclass(frozen=True)
class LabelledObject:
    """An object of interest: a circle with the label a perfect detector would report."""

    label: str
    x_m: float
    y_m: float
    radius_m: float = 0.2


def _box_segments(cx: float, cy: float, width: float, height: float, yaw: float) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    hw, hh = 0.5 * width, 0.5 * height
    corners = np.array([[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]])
    world = corners @ np.array([[c, s], [-s, c]]) + np.array([cx, cy])
    return np.hstack([world, np.roll(world, -1, axis=0)])


@dataclass(frozen=True, eq=False)
class World2D:
    """Static planar obstacles.

    Attributes:
        circles_m: (N, 3) circle centres and radii ``x, y, r``, metres.
        segments_m: (M, 4) wall segments ``x0, y0, x1, y1``, metres (boxes become 4 each).
        objects: labelled objects of interest; each is also a circle obstacle.
    """

    circles_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    segments_m: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    objects: tuple[LabelledObject, ...] = ()

    def __post_init__(self) -> None:
        circles = np.asarray(self.circles_m, dtype=np.float64).reshape(-1, 3)
        segments = np.asarray(self.segments_m, dtype=np.float64).reshape(-1, 4)
        if not (np.all(np.isfinite(circles)) and np.all(np.isfinite(segments))):
            raise SimulationError("world geometry must be finite")
        if np.any(circles[:, 2] <= 0.0):
            raise SimulationError(f"circle radii must be positive, got {circles[:, 2].tolist()}")
        if self.objects:
            extra = np.array([[o.x_m, o.y_m, o.radius_m] for o in self.objects])
            circles = np.vstack([circles, extra])
        object.__setattr__(self, "circles_m", circles)
        object.__setattr__(self, "segments_m", segments)

    @classmethod
    def from_shapes(
        cls,
        circles: Sequence[tuple[float, float, float]] = (),
        boxes: Sequence[tuple[float, float, float, float, float]] = (),
        walls: Sequence[tuple[float, float, float, float]] = (),
        objects: Sequence[LabelledObject] = (),
    ) -> World2D:
        """Build from circles ``(x, y, r)``, boxes ``(cx, cy, width, height, yaw_rad)``
        and walls ``(x0, y0, x1, y1)``, metres."""
        segments: list[FloatArray] = [np.asarray(walls, dtype=np.float64).reshape(-1, 4)]
        segments += [_box_segments(*box) for box in boxes]
        return cls(
            np.asarray(circles, dtype=np.float64).reshape(-1, 3),
            np.vstack(segments),
            tuple(objects),
        )

    @classmethod
    def room(
        cls,
        x_min: float,
        y_min: float,
        x_max: float,
        y_max: float,
        boxes: Sequence[tuple[float, float, float, float, float]] = (),
        objects: Sequence[LabelledObject] = (),
    ) -> World2D:
        """A rectangular room with walls on its border, plus boxes and objects inside."""
        walls = [
            (x_min, y_min, x_max, y_min),
            (x_max, y_min, x_max, y_max),
            (x_max, y_max, x_min, y_max),
            (x_min, y_max, x_min, y_min),
        ]
        return cls.from_shapes(boxes=boxes, walls=walls, objects=objects)

    def clearance(self, points_m: FloatArray) -> FloatArray:
        """(K,) distance from each point (K, 2) to the nearest obstacle surface, metres.

        Negative inside a circle; ``inf`` in an empty world.
        """
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 2)
        best = np.full(pts.shape[0], np.inf)
        if self.circles_m.shape[0]:
            rel = pts[:, None, :] - self.circles_m[None, :, :2]
            best = np.minimum(
                best, (np.hypot(rel[..., 0], rel[..., 1]) - self.circles_m[None, :, 2]).min(axis=1)
            )
        if self.segments_m.shape[0]:
            a = self.segments_m[:, :2]
            e = self.segments_m[:, 2:] - a
            length2 = np.maximum((e * e).sum(axis=1), 1e-18)
            w = pts[:, None, :] - a[None, :, :]
            s = np.clip((w * e[None]).sum(axis=2) / length2, 0.0, 1.0)
            closest = a[None] + s[..., None] * e[None]
            d = np.hypot(pts[:, None, 0] - closest[..., 0], pts[:, None, 1] - closest[..., 1])
            best = np.minimum(best, d.min(axis=1))
        return best

    def cast_scan(
        self,
        origin_m: FloatArray,
        angle0_rad: float,
        increment_rad: float,
        n_beams: int,
        max_range_m: float,
    ) -> FloatArray:
        """Like :meth:`cast_rays` for ``n_beams`` beams at ``angle0 + k·increment`` (world
        frame, increment > 0), culling circles per beam: the result is the same, faster."""
        o = np.asarray(origin_m, dtype=np.float64).reshape(2)
        best = _cast_circles_culled(
            o, self.circles_m, angle0_rad, increment_rad, n_beams, max_range_m
        )
        if self.segments_m.shape[0]:
            angles = np.asarray(angle0_rad + increment_rad * np.arange(n_beams), np.float64)
            walls = World2D(segments_m=self.segments_m)
            best = np.minimum(best, walls.cast_rays(o, angles, max_range_m))
        return np.where(best <= max_range_m, best, np.inf)

    def cast_rays(
        self, origin_m: FloatArray, angles_rad: FloatArray, max_range_m: float
    ) -> FloatArray:
        """(B,) distance along each ray to the first surface, metres; ``inf`` beyond range.

        Rays start at ``origin_m`` (2,) with world-frame directions ``angles_rad`` (B,).
        Circles: the smaller root of |o + t·u − c|² = r²; segments: the 2D cross-product
        solution of o + t·u = a + s·(b − a) with 0 ≤ s ≤ 1. Both over all rays at once.
        """
        o = np.asarray(origin_m, dtype=np.float64).reshape(2)
        u = np.stack([np.cos(angles_rad), np.sin(angles_rad)], axis=1)
        best = np.full(u.shape[0], np.inf)
        circles = self.circles_m
        if circles.shape[0]:
            rel = circles[:, :2] - o
            c2 = (rel * rel).sum(axis=1)
            near = c2 < (max_range_m + circles[:, 2]) ** 2
            rel, c2, r = rel[near], c2[near], circles[near, 2]
            if rel.shape[0]:
                b = u @ rel.T
                disc = b * b - (c2 - r * r)[None, :]
                root = np.sqrt(np.maximum(disc, 0.0))
                t = np.where(c2[None, :] > r[None, :] ** 2, b - root, b + root)
                t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
                best = np.minimum(best, t.min(axis=1))
        if self.segments_m.shape[0]:
            a = self.segments_m[:, :2]
            e = self.segments_m[:, 2:] - a
            w = a - o
            denom = u[:, None, 0] * e[None, :, 1] - u[:, None, 1] * e[None, :, 0]
            safe = np.where(np.abs(denom) > 1e-12, denom, np.nan)
            t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / safe
            s = (w[None, :, 0] * u[:, None, 1] - w[None, :, 1] * u[:, None, 0]) / safe
            ok = (t > 0.0) & (s >= 0.0) & (s <= 1.0)
            best = np.minimum(best, np.where(ok, t, np.inf).min(axis=1))
        return np.where(best <= max_range_m, best, np.inf)


def _cast_circles_culled(
    o: FloatArray,
    circles: FloatArray,
    angle0_rad: float,
    increment_rad: float,
    n_beams: int,
    max_range_m: float,
) -> FloatArray:
    """Ray-cast evenly spaced beams against circles, testing only the beams each circle can
    intercept (its bearing ± asin(r/d)): a few pairs per circle instead of all of them."""
    best = np.full(n_beams, np.inf)
    rel = circles[:, :2] - o
    dist = np.hypot(rel[:, 0], rel[:, 1])
    r = circles[:, 2]
    near = dist < max_range_m + r
    rel, dist, r = rel[near], dist[near], r[near]
    if rel.shape[0] == 0:
        return best
    inside = dist <= r
    half = np.where(inside, np.pi, np.arcsin(np.clip(r / np.maximum(dist, 1e-12), 0.0, 1.0)))
    low = np.arctan2(rel[:, 1], rel[:, 0]) - half - angle0_rad
    low = (low + np.pi) % (2.0 * np.pi) - np.pi
    if increment_rad <= 0.0:
        raise SimulationError(f"beam increment must be positive, got {increment_rad}")
    step = increment_rad
    pair_beam: list[IntArray] = []
    pair_circle: list[IntArray] = []
    for shift in (0.0, 2.0 * np.pi):
        first = np.ceil((low + shift) / step).astype(np.int64)
        last = np.floor((low + shift + 2.0 * half) / step).astype(np.int64)
        first = np.maximum(first, 0)
        last = np.minimum(last, n_beams - 1)
        count = np.maximum(last - first + 1, 0)
        if count.sum() == 0:
            continue
        circle = np.repeat(np.arange(rel.shape[0]), count)
        offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        pair_beam.append(first[circle] + offset)
        pair_circle.append(circle)
    if not pair_beam:
        return best
    beam = np.concatenate(pair_beam)
    circle = np.concatenate(pair_circle)
    angle = angle0_rad + step * beam
    b = np.cos(angle) * rel[circle, 0] + np.sin(angle) * rel[circle, 1]
    c2 = dist[circle] ** 2
    r2 = r[circle] ** 2
    disc = b * b - (c2 - r2)
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(c2 > r2, b - root, b + root)
    t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
    np.minimum.at(best, beam, t)
    return best


class LaserSpec(BaseModel):
    """The simulated planar laser; the defaults are a SICK LMS200 (180°, 0.5°, 8 m).

    Attributes:
        fov_deg: aperture, degrees, centred on the robot's heading.
        resolution_deg: angle between beams, degrees.
        range_min_m: closest valid return, metres.
        range_max_m: farthest return; beyond it a beam reports ``inf``, metres.
        noise_std_m: standard deviation of additive Gaussian range noise, metres.
        dropout_fraction: the share of beams, drawn afresh in every scan, that return
            nothing usable (reported as NaN, as drivers report an invalid echo).
        offset_x_m: the laser's position ahead of the robot's centre, metres.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    fov_deg: float = Field(default=180.0, gt=0.0, le=360.0)
    resolution_deg: float = Field(default=0.5, gt=0.0)
    range_min_m: float = Field(default=0.05, ge=0.0)
    range_max_m: float = Field(default=8.0, gt=0.0)
    noise_std_m: float = Field(default=0.0, ge=0.0)
    dropout_fraction: float = Field(default=0.0, ge=0.0, lt=1.0)
    offset_x_m: float = 0.0

    def bearings_rad(self) -> FloatArray:
        """(B,) beam bearings in the laser frame, radians, from −fov/2 to +fov/2."""
        n = round(self.fov_deg / self.resolution_deg) + 1
        half = math.radians(self.fov_deg) / 2.0
        return np.asarray(-half + math.radians(self.resolution_deg) * np.arange(n), np.float64)


class OdometryDrift(BaseModel):
    """Systematic odometry error, as from a wrong wheel radius and a wrong track width.

    The odometry integrates each step's true motion with its distance scaled by
    1 ± ``distance_fraction`` and ``heading_rad_per_m`` of extra turn per metre travelled;
    the two signs are drawn once from the simulator's seed.

    Attributes:
        distance_fraction: relative error of the distance travelled (0.01: 1 %).
        heading_rad_per_m: heading error per metre travelled, radians.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    distance_fraction: float = Field(default=0.0, ge=0.0, lt=1.0)
    heading_rad_per_m: float = Field(default=0.0, ge=0.0)


class Kinematic2DSim:
    """A disc robot in a :class:`World2D`: sensor source, robot base and clock in one.

    Args:
        world: the obstacles.
        start: initial pose, world frame; the origin facing +X by default.
        robot_radius_m: radius of the robot's disc, metres.
        laser: the laser's specification.
        limits: if given, commands are clipped to its velocity and wheel limits (the base's
            firmware); acceleration is the controller's business.
        substep_s: integration and contact-check step, seconds.
        duration_s: :meth:`read` returns ``None`` once this much time has passed.
        seed: seed of the range noise, the dropped beams and the drift's directions.
        drift: the odometry's error; ``None``: odometry is the true pose.
    """

    def __init__(
        self,
        world: World2D,
        start: Pose2D | None = None,
        robot_radius_m: float = 0.30,
        laser: LaserSpec | None = None,
        limits: DiffDriveLimits | None = None,
        substep_s: float = 0.02,
        duration_s: float | None = None,
        seed: int = 0,
        drift: OdometryDrift | None = None,
    ) -> None:
        if substep_s <= 0.0:
            raise SimulationError(f"substep_s must be positive, got {substep_s}")
        self.world = world
        self.robot_radius_m = robot_radius_m
        self.laser = laser if laser is not None else LaserSpec()
        self.limits = limits
        self.substep_s = substep_s
        self.duration_s = duration_s
        self._rng = np.random.default_rng(seed)
        self._bearings = self.laser.bearings_rad()
        start = start if start is not None else Pose2D(0.0, 0.0, 0.0)
        self._pose = start
        self._odometry = start
        self._drift_scale, self._drift_turn = 1.0, 0.0
        if drift is not None:
            signs = self._rng.choice((-1.0, 1.0), size=2)
            self._drift_scale = 1.0 + float(signs[0]) * drift.distance_fraction
            self._drift_turn = float(signs[1]) * drift.heading_rad_per_m
        self._command = Twist()
        self._time_s = 0.0
        self._collisions = 0
        self._in_contact = False
        start_clearance = float(world.clearance(np.array([[start.x_m, start.y_m]]))[0])
        if start_clearance < robot_radius_m:
            raise SimulationError(
                f"start pose ({start.x_m}, {start.y_m}) overlaps an obstacle: clearance "
                f"{start_clearance:.3f} m < robot radius {robot_radius_m} m"
            )

    @property
    def pose(self) -> Pose2D:
        """The true pose, world frame."""
        return self._pose

    @property
    def odometry(self) -> Pose2D:
        """The odometry pose (the true pose unless the simulator drifts), world frame."""
        return self._odometry

    @property
    def collisions(self) -> int:
        """Number of contacts so far (a contact that lasts several steps counts once)."""
        return self._collisions

    @property
    def in_contact(self) -> bool:
        """Whether a contact is going on (blocked, and not yet clear again)."""
        return self._in_contact

    def now(self) -> float:
        """Simulation time, seconds."""
        return self._time_s

    def send(self, command: Twist) -> None:
        """Hold ``command`` (body frame) until the next one."""
        self._command = (
            clip_to_velocity_limits(command, self.limits) if self.limits is not None else command
        )

    def sleep(self, seconds: float) -> None:
        """Advance time by ``seconds``, moving the robot in sub-steps.

        A sub-step that would make the disc overlap an obstacle is not taken: the robot stays
        put, its command is zeroed, and a contact is counted unless one is already going on
        (a contact ends once the disc is ``CONTACT_RELEASE_M`` clear of every obstacle).
        """
        remaining = seconds
        while remaining > 1e-12:
            dt = min(self.substep_s, remaining)
            nxt = integrate_pose(self._pose, self._command, dt)
            clearance = float(self.world.clearance(np.array([[nxt.x_m, nxt.y_m]]))[0])
            if clearance < self.robot_radius_m:
                if not self._in_contact:
                    self._collisions += 1
                self._in_contact = True
                self._command = Twist()
            else:
                # a contact lasts until the disc is clearly free again, so pushing on against
                # the same obstacle is one collision, not one per command
                if clearance > self.robot_radius_m + CONTACT_RELEASE_M:
                    self._in_contact = False
                self._pose = nxt
                self._odometry = self._odometry_step(dt)
            self._time_s += dt
            remaining -= dt

    def _odometry_step(self, dt: float) -> Pose2D:
        """The odometry after a step of ``dt`` under the held command, with the drift."""
        if self._drift_scale == 1.0 and self._drift_turn == 0.0:
            return self._pose
        v, w = self._command.linear_mps, self._command.angular_radps
        drifted = Twist(v * self._drift_scale, w + self._drift_turn * abs(v))
        return integrate_pose(self._odometry, drifted, dt)

    def scan(self) -> LaserScan:
        """A scan from the current pose at the current time."""
        p = self._pose
        origin = np.array(
            [
                p.x_m + self.laser.offset_x_m * math.cos(p.theta_rad),
                p.y_m + self.laser.offset_x_m * math.sin(p.theta_rad),
            ]
        )
        ranges = self.world.cast_scan(
            origin,
            p.theta_rad + float(self._bearings[0]),
            math.radians(self.laser.resolution_deg),
            int(self._bearings.size),
            self.laser.range_max_m,
        )
        if self.laser.noise_std_m > 0.0:
            ranges = ranges + self._rng.normal(0.0, self.laser.noise_std_m, ranges.shape)
        if self.laser.dropout_fraction > 0.0:
            dropped = self._rng.random(ranges.shape) < self.laser.dropout_fraction
            ranges = np.where(dropped, np.nan, ranges)
        return LaserScan(
            stamp_s=self._time_s,
            frame_id="laser",
            angle_min_rad=float(self._bearings[0]),
            angle_increment_rad=math.radians(self.laser.resolution_deg),
            range_min_m=self.laser.range_min_m,
            range_max_m=self.laser.range_max_m,
            ranges_m=ranges,
        )

    def read(self) -> SensorFrame | None:
        """The current frame (scan, odometry pose, commanded twist), or ``None`` when over."""
        if self.duration_s is not None and self._time_s >= self.duration_s - 1e-9:
            return None
        return SensorFrame(
            stamp_s=self._time_s,
            scan=self.scan(),
            pose=self._odometry,
            twist=self._command,
            ground_truth=self._pose,
            collisions=self._collisions,
        )
