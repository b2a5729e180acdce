"""Camera frames of a scenario with their ground truth, the robot placed at given poses.

:func:`truth_frames` places the simulated robot at each pose in turn (static poses, or a
drive sampled once per camera period by
:func:`~lcfusion.adapters.sim.scene_generator.drive_path`), takes one laser scan and one
image there, and yields them with the ground truth of that instant. Sim time advances by one
camera period per frame, so stamps are 0, T, 2T, … (T = 1 / ``camera.rate_hz``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from lcfusion.adapters.sim.ground_truth import GroundTruthRenderer
from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.adapters.sim.simulator import MujocoSimulator
from lcfusion.core.ground_truth import TruthFrame
from lcfusion.core.types import Pose2D, Twist

__all__ = ["truth_frames"]


def truth_frames(
    scenario: Scenario, poses: Sequence[Pose2D], seed: int | None = None
) -> Iterator[TruthFrame]:
    """One camera frame with ground truth per pose of the robot (world frame).

    The simulator and its renderers live as long as the iteration and are closed at its end
    (or when the generator is closed early).

    Raises:
        SimulationError: MuJoCo or its renderer is unavailable, or a pose overlaps a solid.
    """
    period_s = 1.0 / scenario.camera.rate_hz
    duration_s = period_s * (len(poses) + 1)
    with (
        MujocoSimulator(scenario, seed=seed, duration_s=duration_s) as sim,
        GroundTruthRenderer(sim) as truth,
    ):
        sim.send(Twist())
        for pose in poses:
            sim.place(pose)
            frame = sim.snapshot()
            yield TruthFrame(frame, truth.truth(frame.stamp_s), period_s)
            sim.sleep(period_s)
