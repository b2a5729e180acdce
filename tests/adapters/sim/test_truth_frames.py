"""Frames with ground truth at given robot poses."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from lcfusion.adapters.sim.scenario import Scenario, parse_scenario
from lcfusion.adapters.sim.truth_frames import truth_frames
from lcfusion.core.types import Pose2D
from lcfusion.errors import ScenarioError, SimulationError

BOX = {
    "name": "carton",
    "position_m": [2.5, 0.0],
    "geometry": {"shape": "box", "size_m": [0.5, 0.5, 0.6]},
}


@pytest.mark.sim
@pytest.mark.usefixtures("can_render")
def test_each_pose_gives_one_frame_with_its_truth_one_camera_period_apart(
    empty_room: Callable[..., Scenario],
) -> None:
    scenario = empty_room(objects=[{**BOX, "label": "carton", "texture": {"skimage": "coffee"}}])
    poses = [Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.5, 0.0), Pose2D(0.0, 0.5, math.pi)]
    frames = list(truth_frames(scenario, poses))
    period = 1.0 / scenario.camera.rate_hz
    assert [f.frame.stamp_s for f in frames] == pytest.approx([0.0, period, 2 * period])
    assert [f.truth.stamp_s for f in frames] == [f.frame.stamp_s for f in frames]
    assert [f.frame.pose for f in frames] == poses
    assert all(f.frame.image is not None and f.frame.camera is not None for f in frames)
    carton = [f.truth.objects[0] for f in frames]
    assert carton[0].in_view
    assert carton[0].laser_beams > 0
    assert carton[1].position_laser_m[1] == pytest.approx(-0.5)
    assert not carton[2].in_view
    assert carton[2].laser_beams == 0


@pytest.mark.sim
@pytest.mark.usefixtures("can_render")
def test_a_pose_inside_a_solid_is_an_error(empty_room: Callable[..., Scenario]) -> None:
    scenario = empty_room(obstacles=[BOX])
    with pytest.raises(SimulationError, match="obstacle_0"):
        list(truth_frames(scenario, [Pose2D(2.5, 0.0, 0.0)]))


def test_a_scenario_without_a_goal_is_accepted_only_for_evaluation() -> None:
    data = {"name": "held", "robot": {"start": {"x_m": 1.0, "y_m": 0.5, "theta_deg": 90.0}}}
    with pytest.raises(ScenarioError, match="mission"):
        parse_scenario(data)
    held = parse_scenario(data, goal_optional=True)
    assert not held.goal_given
    assert (held.mission.goal.x_m, held.mission.goal.y_m, held.mission.goal.theta_deg) == (
        1.0,
        0.5,
        90.0,
    )
    with_goal = parse_scenario(
        {**data, "mission": {"goal": {"x_m": 2.0, "y_m": 0.0}}}, goal_optional=True
    )
    assert with_goal.goal_given
    with pytest.raises(ScenarioError, match="goal_given"):
        parse_scenario({**data, "goal_given": False}, goal_optional=True)
