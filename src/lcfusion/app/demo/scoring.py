"""Scoring a demo run: every pass rule stated once, as pure functions over what was recorded.

The checks of a run (:func:`score_run`), each a :class:`Check` with its detail:

* **goal reached** — the mission ended at the goal pose (position and yaw tolerances);
* **stop at each object of interest** — a stop whose object (estimated from the robot's pose
  and the detection) lies within ``STOP_MATCH_M`` of the object's footprint, with its label;
* **dwell at each object** — that stop lasted the scenario's ``dwell_s`` within
  ``DWELL_SLACK_S``;
* **no stop elsewhere** — every stop belongs to an object of interest;
* **no collision**;
* **detection accuracy** — of the confident detections (score ≥ ``min_score``, range ≤
  ``max_detection_distance_m``) lying on a labelled solid (centroid within ``ON_SOLID_M`` of
  its footprint), at least ``MIN_ACCURACY`` carry its label; checked only when some fell on
  one.

A run passes when every check passes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from lcfusion.adapters.sim.scenario import Scenario, footprint_distance_m
from lcfusion.app.demo.run import DemoRun, SeenDetection
from lcfusion.app.mission import StopRecord
from lcfusion.core.types import Detection

__all__ = [
    "DWELL_SLACK_S",
    "MIN_ACCURACY",
    "ON_SOLID_M",
    "STOP_MATCH_M",
    "Accuracy",
    "Check",
    "ObjectCheck",
    "Score",
    "check_objects",
    "detection_accuracy",
    "score_run",
    "stray_stops",
]

#: A detection lies on a scenario solid when its cluster centroid is this close to the
#: solid's footprint, metres.
ON_SOLID_M = 0.35
#: A stop belongs to an object when the estimated object position is this close, metres.
STOP_MATCH_M = 0.6
#: Allowed difference between the measured and the configured dwell, seconds.
DWELL_SLACK_S = 0.5
#: Smallest passing detection accuracy.
MIN_ACCURACY = 0.8


@dataclass(frozen=True)
class ObjectCheck:
    """Whether the robot stopped at one object of interest with the right label."""

    name: str
    label: str
    stopped: bool
    stop_label: str | None
    dwell_s: float | None


@dataclass(frozen=True)
class Accuracy:
    """How the confident detections on labelled objects were labelled.

    Attributes:
        value: the fraction carrying the object's label, or ``None`` when none fell on one.
        on_objects: confident detections lying on a labelled solid.
        false_alarms: confident detections with an interest label lying on no labelled solid.
    """

    value: float | None
    on_objects: int
    false_alarms: int


@dataclass(frozen=True)
class Check:
    """One pass/fail check of a run and the figures behind it."""

    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class Score:
    """Every check of a run, and the per-object and accuracy figures they came from."""

    checks: tuple[Check, ...]
    objects: tuple[ObjectCheck, ...]
    accuracy: Accuracy

    @property
    def passed(self) -> bool:
        """Whether every check passed."""
        return all(check.passed for check in self.checks)


def check_objects(
    scenario: Scenario, stops: Sequence[StopRecord], positions: dict[int, tuple[float, float]]
) -> list[ObjectCheck]:
    """Per object of interest: the first stop whose estimated object lies on it."""
    checks = []
    interest = set(scenario.interest_labels)
    for obj in scenario.objects:
        if obj.label not in interest:
            continue
        match: StopRecord | None = None
        for index, stop in enumerate(stops):
            if index in positions and footprint_distance_m(obj, *positions[index]) < STOP_MATCH_M:
                match = stop
                break
        checks.append(
            ObjectCheck(
                name=obj.name or obj.label,
                label=obj.label,
                stopped=match is not None and match.label == obj.label,
                stop_label=None if match is None else match.label,
                dwell_s=None if match is None else match.t_end - match.t_start,
            )
        )
    return checks


def stray_stops(objects: Sequence[ObjectCheck], stops: Sequence[StopRecord]) -> int:
    """Stops that belong to no object of interest."""
    return len(stops) - sum(o.stop_label is not None for o in objects)


def _confident(scenario: Scenario, detection: Detection) -> bool:
    """Whether the mission would act on ``detection`` (its score and range pass the rule)."""
    spec = scenario.mission
    return (
        detection.score >= spec.min_score and detection.distance_m <= spec.max_detection_distance_m
    )


def detection_accuracy(scenario: Scenario, seen: Sequence[SeenDetection]) -> Accuracy:
    """Score the detections the mission would act on against the scenario's labels."""
    interest = set(scenario.interest_labels)
    on_objects = correct = false_alarms = 0
    for item in seen:
        detection, (x, y) = item.detection, item.world_xy_m
        if not _confident(scenario, detection):
            continue
        nearest = min(scenario.solids, key=lambda s: footprint_distance_m(s, x, y), default=None)
        on_solid = nearest is not None and footprint_distance_m(nearest, x, y) <= ON_SOLID_M
        label = getattr(nearest, "label", None) if on_solid else None
        if label is None:
            false_alarms += detection.label in interest
            continue
        on_objects += 1
        correct += detection.label == label
    return Accuracy(correct / on_objects if on_objects else None, on_objects, false_alarms)


def _goal_check(scenario: Scenario, run: DemoRun) -> Check:
    mission = run.mission
    goal = scenario.mission.goal
    pose = mission.final_pose
    if pose is None:
        return Check("goal reached", mission.goal_reached, "no odometry")
    error_m = math.hypot(pose.x_m - goal.x_m, pose.y_m - goal.y_m)
    yaw_error = math.degrees(
        abs(
            math.atan2(
                math.sin(pose.theta_rad - goal.theta_rad),
                math.cos(pose.theta_rad - goal.theta_rad),
            )
        )
    )
    detail = (
        f"final pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m, {math.degrees(pose.theta_rad):.1f}°;"
        f" error {error_m:.3f} m, {yaw_error:.1f}° (tolerance {goal.position_tolerance_m} m,"
        f" {goal.yaw_tolerance_deg}°); ended by {mission.end_reason}"
    )
    return Check("goal reached", mission.goal_reached, detail)


def _object_checks(scenario: Scenario, objects: Sequence[ObjectCheck]) -> list[Check]:
    checks = []
    dwell = scenario.mission.dwell_s
    for obj in objects:
        stopped = "no stop" if obj.dwell_s is None else f"stopped {obj.dwell_s:.2f} s"
        label = obj.stop_label or "-"
        checks.append(
            Check(f"stop at {obj.name} ({obj.label})", obj.stopped, f"{stopped}, label {label!r}")
        )
        if obj.dwell_s is not None:
            ok = abs(obj.dwell_s - dwell) <= DWELL_SLACK_S
            checks.append(Check(f"dwell at {obj.name}", ok, f"{obj.dwell_s:.2f} s (≈ {dwell} s)"))
    return checks


def score_run(scenario: Scenario, run: DemoRun) -> Score:
    """Every check of ``run`` (see the module docstring)."""
    mission = run.mission
    objects = check_objects(scenario, mission.stops, run.stop_positions)
    accuracy = detection_accuracy(scenario, run.seen)
    stray = stray_stops(objects, mission.stops)
    checks = [_goal_check(scenario, run), *_object_checks(scenario, objects)]
    checks.append(Check("no stop elsewhere", stray == 0, f"{stray} stops at no object of interest"))
    checks.append(
        Check("no collision", mission.collisions == 0, f"{mission.collisions} collisions")
    )
    if accuracy.value is not None:
        checks.append(
            Check(
                "detection accuracy",
                accuracy.value >= MIN_ACCURACY,
                f"{accuracy.value:.1%} of {accuracy.on_objects} confident detections on "
                f"labelled objects carry the expected label (≥ {MIN_ACCURACY * 100:.0f} %); "
                f"{accuracy.false_alarms} false alarms elsewhere",
            )
        )
    return Score(tuple(checks), tuple(objects), accuracy)
