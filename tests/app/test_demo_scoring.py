"""The demo's pass rules, each on hand-made runs of the thesis lab (no simulator needed)."""

from __future__ import annotations

import pytest
from tests.fakes import detection_at

from lcfusion.adapters.sim import load_scenario
from lcfusion.adapters.sim.scenario import footprint_distance_m
from lcfusion.app.demo import DemoRun, SeenDetection, score_run
from lcfusion.app.demo.scoring import DWELL_SLACK_S, STOP_MATCH_M
from lcfusion.app.mission import MissionResult, StopRecord
from lcfusion.core.types import Pose2D

LAB = load_scenario("thesis_lab")
#: The espresso box (the lab's one object of interest) and a carton, world frame, metres.
ESPRESSO_XY = (2.9, 2.0)
CARTON_XY = (3.4, 3.6)
GOAL = Pose2D(5.0, 5.2, 0.2618)


def _stop(label: str = "espresso", dwell_s: float = 10.0) -> StopRecord:
    return StopRecord(label, 2.5, 3.0, 3.0 + dwell_s, 1.7, Pose2D(1.5, 1.0, 0.6), "stop.png")


def _run(
    stops: list[StopRecord] | None = None,
    positions: dict[int, tuple[float, float]] | None = None,
    goal_reached: bool = True,
    collisions: int = 0,
    seen: list[SeenDetection] | None = None,
) -> DemoRun:
    stops = [_stop()] if stops is None else stops
    mission = MissionResult(
        goal_reached=goal_reached,
        final_pose=GOAL,
        stops=stops,
        collisions=collisions,
        end_reason="goal_reached" if goal_reached else "timeout",
    )
    return DemoRun(
        mission,
        seen=[] if seen is None else seen,
        stop_positions={0: ESPRESSO_XY} if positions is None else positions,
    )


def _check(run: DemoRun, name: str) -> bool:
    (check,) = [c for c in score_run(LAB, run).checks if c.name == name]
    return check.passed


def test_a_clean_run_passes_every_check() -> None:
    score = score_run(LAB, _run())
    assert score.passed
    assert [c.name for c in score.checks] == [
        "goal reached",
        "stop at espresso_box (espresso)",
        "dwell at espresso_box",
        "no stop elsewhere",
        "no collision",
    ]


def test_the_goal_check_follows_the_mission_and_reports_the_pose_error() -> None:
    assert not _check(_run(goal_reached=False), "goal reached")
    (goal,) = [c for c in score_run(LAB, _run()).checks if c.name == "goal reached"]
    assert "error 0.000 m, 0.0°" in goal.detail


def test_a_stop_counts_only_near_the_object_and_with_its_label() -> None:
    (box,) = LAB.objects
    x, y = ESPRESSO_XY
    half = 1.0 - footprint_distance_m(box, x + 1.0, y)  # the footprint's half-width along x
    near = (x + half + 0.9 * STOP_MATCH_M, y)
    far = (x + half + 1.1 * STOP_MATCH_M, y)
    assert _check(_run(positions={0: near}), "stop at espresso_box (espresso)")
    assert not _check(_run(positions={0: far}), "stop at espresso_box (espresso)")
    wrong = _run(stops=[_stop("carton")])
    assert not _check(wrong, "stop at espresso_box (espresso)")
    assert not score_run(LAB, wrong).passed


def test_the_dwell_must_match_the_scenarios_within_the_slack() -> None:
    assert _check(_run(stops=[_stop(dwell_s=10.0 + 0.9 * DWELL_SLACK_S)]), "dwell at espresso_box")
    assert not _check(
        _run(stops=[_stop(dwell_s=10.0 + 1.1 * DWELL_SLACK_S)]), "dwell at espresso_box"
    )


def test_a_stop_at_no_object_of_interest_fails_the_run() -> None:
    run = _run(stops=[_stop(), _stop()], positions={0: ESPRESSO_XY, 1: CARTON_XY})
    assert not _check(run, "no stop elsewhere")
    assert _check(run, "stop at espresso_box (espresso)")


def test_any_collision_fails_the_run() -> None:
    assert not _check(_run(collisions=1), "no collision")


def test_detection_accuracy_counts_confident_detections_on_labelled_objects() -> None:
    right = SeenDetection(detection_at("espresso", 2.5, 1.5), ESPRESSO_XY)
    wrong = SeenDetection(detection_at("carton", 2.5, 1.5), ESPRESSO_XY)
    timid = SeenDetection(detection_at("carton", 0.5, 1.5), ESPRESSO_XY)  # below min_score
    stray = SeenDetection(detection_at("espresso", 2.5, 1.5), (0.0, 4.0))  # on no solid
    score = score_run(LAB, _run(seen=[right] * 4 + [wrong, timid, stray]))
    assert score.accuracy.value == pytest.approx(0.8)
    assert (score.accuracy.on_objects, score.accuracy.false_alarms) == (5, 1)
    assert _check(_run(seen=[right] * 4 + [wrong]), "detection accuracy")
    assert not _check(_run(seen=[right] * 3 + [wrong] * 2), "detection accuracy")


def test_without_confident_detections_on_objects_accuracy_is_not_checked() -> None:
    score = score_run(LAB, _run(seen=[SeenDetection(detection_at("carton", 0.5, 1.5), CARTON_XY)]))
    assert score.accuracy.value is None
    assert "detection accuracy" not in [c.name for c in score.checks]
