"""BARN episodes: one controller, one BARN world, driven by the mission loop.

An episode is :func:`~lcfusion.app.mission.run_mission` in the world's 2D simulator (built by
:meth:`~lcfusion.adapters.sim.barn.BarnWorlds.simulator`), from the BARN start towards the BARN
goal, with no detector and BARN's end rules, as upstream ``run.py`` judges them:

* the first contact ends the episode as a ``"collision"``, also one in the last control
  period before the timeout;
* being within 1 m of the goal before the timeout ends it as a ``"success"``;
* the controller's map showing that no path to the goal exists ends it as ``"no_path"``;
* otherwise it ends at the timeout (100 s) as a ``"timeout"``.

A collision outranks the timeout, and the timeout a success at the same instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lcfusion.adapters.sim.barn import (
    BARN_GOAL,
    BARN_SUCCESS_RADIUS_M,
    BARN_TIMEOUT_S,
    BarnWorlds,
    barn_metric,
)
from lcfusion.app.mission import MissionConfig, run_mission
from lcfusion.core.frames import SensorFrame
from lcfusion.core.navigation import ControllerConfig, TrajectorySample

__all__ = ["BarnEpisode", "run_barn_episode"]


@dataclass
class BarnEpisode:
    """One run of one controller in one world.

    Attributes:
        world: world index.
        status: ``"success"``, ``"collision"``, ``"no_path"`` or ``"timeout"``.
        time_s: simulated time until the end, seconds.
        path_length_m: reference path length, metres.
        metric: the BARN score.
        stalls: stalls found by the progress checker.
        trajectory: samples, when recorded.
    """

    world: int
    status: str
    time_s: float
    path_length_m: float
    metric: float
    stalls: int = 0
    trajectory: list[TrajectorySample] = field(default_factory=list)


def _barn_end(frame: SensorFrame) -> str | None:
    """BARN's end condition on a frame: a contact so far, else the goal within 1 m.

    The distance to the goal is the true one (the frame's ground truth), not the odometry's.
    """
    if frame.collisions:
        return "collision"
    pose = frame.ground_truth if frame.ground_truth is not None else frame.pose
    if pose is not None and (
        math.hypot(pose.x_m - BARN_GOAL.x_m, pose.y_m - BARN_GOAL.y_m) < BARN_SUCCESS_RADIUS_M
    ):
        return "success"
    return None


def run_barn_episode(
    worlds: BarnWorlds,
    index: int,
    config: ControllerConfig,
    record: bool = False,
    timeout_s: float = BARN_TIMEOUT_S,
    noisy: bool = False,
) -> BarnEpisode:
    """Drive ``config``'s controller from the BARN start towards the goal in world ``index``.

    Args:
        worlds: the BARN data.
        index: the world.
        config: the controller (its ``control_period_s`` is the step); a goal tolerance
            well inside 1 m (:func:`~lcfusion.adapters.sim.barn.barn_controllers` gives
            0.25 m), so that the episode, on the true pose, decides the success.
        record: keep the trajectory (one sample per control period).
        timeout_s: the episode's time budget, seconds of simulated time.
        noisy: noisy laser and drifting odometry (:meth:`BarnWorlds.simulator`).
    """
    sim = worlds.simulator(index, noisy)
    mission = MissionConfig(
        goal=(BARN_GOAL.x_m, BARN_GOAL.y_m, BARN_GOAL.theta_rad),
        controller=config,
        timeout_s=timeout_s,
    )
    result = run_mission(sim, sim, sim, mission, until=_barn_end)
    # A contact in the last period before the timeout reaches only the collision count.
    if result.collisions:
        status = "collision"
    elif result.end_reason in ("success", "no_path"):
        status = result.end_reason
    else:
        status = "timeout"
    length = worlds.path_length_m(index)
    return BarnEpisode(
        world=index,
        status=status,
        time_s=result.sim_seconds,
        path_length_m=length,
        metric=barn_metric(status == "success", result.sim_seconds, length),
        stalls=result.stalls,
        trajectory=result.trajectory if record else [],
    )
