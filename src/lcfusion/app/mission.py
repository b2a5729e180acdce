"""The navigate-and-interact mission: drive to a goal, stop at objects of interest on the way.

The loop runs over the ports only (:class:`~lcfusion.core.ports.SensorSource`,
:class:`~lcfusion.core.ports.RobotBase`, :class:`~lcfusion.core.ports.Clock`), so the same
code drives the 2D simulator, the MuJoCo simulator, a bag replay, a real robot and the BARN
episodes. Per step:

1. read a frame; stop the robot and end if the source has ended, once the timeout has
   passed (the frame read then still updates the final pose and the collision count), or if
   the caller's end condition (``until``) names a reason for this frame;
2. unless dwelling, ask the detector (if any) for detections; an object of interest (label in
   the configured set, score ≥ min, distance ≤ max, not one already visited) starts a stop:
   zero velocity, one capture through the callback, ``dwell_s`` of the mission's clock;
3. otherwise the :class:`~lcfusion.core.navigation.NavigationController` computes the command;
4. send it, log ``(t, x, y, θ, v, ω, mode)``, sleep one control period.

The mission ends when the goal is reached (position and yaw), the controller's map shows
that no path to it exists (``"no_path"``), the source ends, the end condition says so, or the
timeout passes: steps start while less than ``timeout_s`` has
passed, so a simulated mission ends at ``timeout_s`` exactly. It is deterministic for a
deterministic source and clock.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.frames import SensorFrame
from lcfusion.core.navigation import (
    ControllerConfig,
    Mode,
    NavigationController,
    TrajectorySample,
)
from lcfusion.core.navigation.trajectory import TRAJECTORY_COLUMNS
from lcfusion.core.ports import Clock, FrameDetector, RobotBase, SensorSource
from lcfusion.core.types import Detection, Pose2D, Twist

__all__ = [
    "CaptureCallback",
    "EndCondition",
    "InterestConfig",
    "MissionConfig",
    "MissionResult",
    "StopRecord",
    "run_mission",
    "write_trajectory_csv",
]

#: The mode logged while the mission holds the robot at an object of interest.
DWELL_MODE = "dwell"
#: The controller's modes that end the mission, and the end reasons they give.
_END_MODES = {Mode.GOAL_REACHED: "goal_reached", Mode.NO_PATH: "no_path"}
#: Slack of the timeout test, seconds: a simulator's clock sums sub-steps, so after
#: ``timeout_s / period`` steps it may read a hair below ``timeout_s``.
_TIME_SLACK_S = 1e-9


#: ``capture(frame, detection, stop_index) -> image path or None``: saves the annotated image.
CaptureCallback = Callable[[SensorFrame, Detection, int], "str | None"]
#: ``until(frame) -> reason or None``: a caller's end condition, judged on every frame read.
EndCondition = Callable[[SensorFrame], "str | None"]


class InterestConfig(BaseModel):
    """Which detections stop the robot, and for how long.

    Attributes:
        labels: labels of interest; empty means every label.
        min_score: smallest accepted detection score.
        max_distance_m: farthest accepted detection, metres.
        dwell_s: how long the robot stays stopped, seconds (of the mission's clock).
        same_object_m: a detection within this distance of an already visited object
            (world positions estimated from pose, range and bearing) is the same object and
            does not stop the robot again, metres. A detection whose track (``track_id``,
            when the run tracks) was stopped at never stops the robot again, wherever the
            object has gone since; a track confirmed only after its object's stop (found at
            a visited object's position) takes that stop over.
        rearm_s: without a pose, the same label cannot stop the robot again for this long,
            seconds.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    labels: tuple[str, ...] = ()
    min_score: float = 0.5
    max_distance_m: float = Field(default=1.5, gt=0.0)
    dwell_s: float = Field(default=10.0, ge=0.0)
    same_object_m: float = Field(default=1.0, ge=0.0)
    rearm_s: float = Field(default=30.0, ge=0.0)


class MissionConfig(BaseModel):
    """A mission: the goal, the controller, the interest rule and the time budget.

    Attributes:
        goal: goal pose ``(x_m, y_m, theta_rad)``, world frame.
        controller: navigation parameters (its ``control_period_s`` is the loop period).
        interest: the object-of-interest stop rule.
        timeout_s: give up after this long, seconds (of the mission's clock).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    goal: tuple[float, float, float]
    controller: ControllerConfig = ControllerConfig()
    interest: InterestConfig = InterestConfig()
    timeout_s: float = Field(default=300.0, gt=0.0)


@dataclass(frozen=True)
class StopRecord:
    """One stop at an object of interest.

    Attributes:
        label: the detection's label.
        score: its score.
        t_start: time the robot was commanded to stop, seconds.
        t_end: time the robot moved on, seconds.
        distance_m: range to the object when detected, metres.
        pose: the robot's pose at the stop, or ``None`` when odometry was missing.
        image: what the capture callback returned (a path), or ``None``.
    """

    label: str
    score: float
    t_start: float
    t_end: float
    distance_m: float
    pose: Pose2D | None
    image: str | None


@dataclass
class MissionResult:
    """The outcome of :func:`run_mission`.

    Attributes:
        goal_reached: the controller reported the goal reached (position and yaw).
        final_pose: the last odometry pose, or ``None``.
        stops: every stop at an object of interest.
        collisions: contacts reported by the source (``SensorFrame.collisions``), or 0.
        sim_seconds: mission clock time from start to end, seconds.
        end_reason: ``"goal_reached"``, ``"no_path"``, ``"timeout"``, ``"source_ended"`` or
            the reason the end condition returned.
        trajectory: one sample per step.
        stalls: stalls detected by the controller's progress checker.
    """

    goal_reached: bool
    final_pose: Pose2D | None
    stops: list[StopRecord] = field(default_factory=list)
    collisions: int = 0
    sim_seconds: float = 0.0
    end_reason: str = "timeout"
    trajectory: list[TrajectorySample] = field(default_factory=list)
    stalls: int = 0


@dataclass
class _Dwell:
    detection: Detection
    t_start: float
    pose: Pose2D | None
    image: str | None

    def record(self, t_end: float) -> StopRecord:
        det = self.detection
        return StopRecord(
            det.label,
            float(det.score),
            self.t_start,
            t_end,
            float(det.distance_m),
            self.pose,
            self.image,
        )


def _object_position(pose: Pose2D, detection: Detection) -> tuple[float, float]:
    heading = pose.theta_rad + detection.bearing_rad
    return (
        pose.x_m + detection.distance_m * math.cos(heading),
        pose.y_m + detection.distance_m * math.sin(heading),
    )


class _InterestMemory:
    """Decides which detection starts a stop, remembering the objects already visited."""

    def __init__(self, config: InterestConfig) -> None:
        self.config = config
        self.visited: list[tuple[str, float, float]] = []
        self.visited_tracks: set[int] = set()
        self.last_stop_s: dict[str, float] = {}

    def pick(
        self, detections: Sequence[Detection], pose: Pose2D | None, now_s: float
    ) -> Detection | None:
        cfg = self.config
        for det in sorted(detections, key=lambda d: d.distance_m):
            if cfg.labels and det.label not in cfg.labels:
                continue
            if det.score < cfg.min_score or det.distance_m > cfg.max_distance_m:
                continue
            if det.track_id is not None and det.track_id in self.visited_tracks:
                continue
            if pose is None:
                if now_s - self.last_stop_s.get(det.label, -math.inf) < cfg.rearm_s:
                    continue
            else:
                x, y = _object_position(pose, det)
                if any(
                    label == det.label and math.hypot(x - vx, y - vy) < cfg.same_object_m
                    for label, vx, vy in self.visited
                ):
                    # A track confirmed after its object's stop takes the stop over: it will
                    # not stop the robot again, wherever the object goes.
                    if det.track_id is not None:
                        self.visited_tracks.add(det.track_id)
                    continue
            return det
        return None

    def remember(self, det: Detection, pose: Pose2D | None, now_s: float) -> None:
        self.last_stop_s[det.label] = now_s
        if det.track_id is not None:
            self.visited_tracks.add(det.track_id)
        if pose is not None:
            self.visited.append((det.label, *_object_position(pose, det)))


def _end_reason(
    frame: SensorFrame, elapsed_s: float, timeout_s: float, until: EndCondition | None
) -> str | None:
    """``"timeout"`` once ``timeout_s`` has passed, else what ``until`` says of ``frame``."""
    if elapsed_s >= timeout_s - _TIME_SLACK_S:
        return "timeout"
    return until(frame) if until is not None else None


def run_mission(
    source: SensorSource,
    base: RobotBase,
    clock: Clock,
    config: MissionConfig,
    detector: FrameDetector | None = None,
    capture: CaptureCallback | None = None,
    on_step: Callable[[TrajectorySample], None] | None = None,
    until: EndCondition | None = None,
) -> MissionResult:
    """Run the navigate-and-interact loop until the goal, the timeout, or the source's end.

    Args:
        source: frames (scan + odometry pose; ``collisions`` is read if present).
        base: receives one command per step (and a final stop).
        clock: the mission's time; ``sleep`` advances a simulator.
        config: goal, controller, interest rule, timeout.
        detector: optional :class:`~lcfusion.core.ports.FrameDetector`; its detections may stop
            the robot.
        capture: optional callback that saves the annotated image at each stop.
        on_step: optional observer of every logged sample (progress bars).
        until: optional end condition, asked of each frame read before the timeout: a
            reason ends the mission with that ``end_reason``.
    """
    controller = NavigationController(config.controller)
    controller.set_goal(Pose2D(*config.goal))
    memory = _InterestMemory(config.interest)
    start = clock.now()
    result = MissionResult(goal_reached=False, final_pose=None)
    dwell: _Dwell | None = None
    while True:
        frame = source.read()
        # After the read: a live source may block for its frame timeout and then hand back the
        # last (stale) frame, whose age the watchdog must see in full.
        now = clock.now()
        if frame is None:
            result.end_reason = "source_ended"
            break
        pose = frame.pose
        result.final_pose = pose if pose is not None else result.final_pose
        result.collisions = frame.collisions if frame.collisions is not None else result.collisions
        reason = _end_reason(frame, now - start, config.timeout_s, until)
        if reason is not None:
            result.end_reason = reason
            break
        if dwell is not None and now - dwell.t_start >= config.interest.dwell_s:
            result.stops.append(dwell.record(now))
            dwell = None
            controller.pause()
        if dwell is None and detector is not None:
            chosen = memory.pick(detector(frame).detections, pose, now)
            if chosen is not None:
                memory.remember(chosen, pose, now)
                base.send(Twist())
                image = capture(frame, chosen, len(result.stops)) if capture else None
                dwell = _Dwell(chosen, now, pose, image)
        if dwell is not None:
            command, mode, ended = Twist(), DWELL_MODE, None
        else:
            out = controller.step(now, frame.scan, pose, frame.stamp_s if pose else None)
            command, mode, ended = out.twist, out.mode.value, _END_MODES.get(out.mode)
            result.goal_reached = out.mode is Mode.GOAL_REACHED
        base.send(command)
        if pose is not None:
            sample = TrajectorySample(
                now - start,
                pose.x_m,
                pose.y_m,
                pose.theta_rad,
                command.linear_mps,
                command.angular_radps,
                mode,
            )
            result.trajectory.append(sample)
            if on_step is not None:
                on_step(sample)
        if ended is not None:
            result.end_reason = ended
            break
        clock.sleep(config.controller.control_period_s)
    base.send(Twist())
    result.sim_seconds = clock.now() - start
    result.stalls = controller.stalls
    return result


def write_trajectory_csv(path: Path, samples: Sequence[TrajectorySample]) -> Path:
    """Write ``samples`` as CSV with the header ``t_s,x_m,y_m,theta_rad,v_mps,omega_radps,mode``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRAJECTORY_COLUMNS)
        for s in samples:
            writer.writerow(
                [
                    f"{s.t_s:.3f}",
                    f"{s.x_m:.4f}",
                    f"{s.y_m:.4f}",
                    f"{s.theta_rad:.4f}",
                    f"{s.v_mps:.4f}",
                    f"{s.omega_radps:.4f}",
                    s.mode,
                ]
            )
    return path
