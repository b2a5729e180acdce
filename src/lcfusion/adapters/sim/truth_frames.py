"""Camera frames of a scenario with their ground truth, the robot placed at given poses.

:func:`drive_poses` integrates constant-velocity segments into the robot's poses at the
camera's period (exact ICC kinematics); :func:`truth_frames` places the simulated robot at
each pose in turn, takes one laser scan and one image there, and yields them with the ground
truth of that instant. Sim time advances by one camera period per frame, so stamps are
0, T, 2T, … (T = 1 / ``camera.rate_hz``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence

from lcfusion.adapters.sim.ground_truth import GroundTruthRenderer
from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.adapters.sim.simulator import MujocoSimulator
from lcfusion.core.frames import SensorFrame
from lcfusion.core.ground_truth import TruthFrame
from lcfusion.core.navigation.kinematics import integrate_pose
from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import SimulationError

__all__ = ["drive_poses", "truth_frames"]


def drive_poses(
    start: Pose2D, segments: Sequence[tuple[float, float, float]], period_s: float
) -> tuple[Pose2D, ...]:
    """The poses at t = 0, T, 2T, … along constant (v m/s, ω rad/s, duration s) segments.

    The first pose is ``start`` (t = 0), the last the one at the last whole period within the
    segments' total duration; a pose between segment ends integrates across them.

    Raises:
        SimulationError: a non-positive period or a negative duration.
    """
    if not (period_s > 0.0 and math.isfinite(period_s)):
        raise SimulationError(f"period_s must be positive, got {period_s}")
    if any(duration < 0.0 for _, _, duration in segments):
        raise SimulationError(f"drive segment durations must be >= 0, got {list(segments)}")
    ends = list(itertools.accumulate(duration for _, _, duration in segments))
    total = ends[-1] if ends else 0.0
    poses = [start]
    pose, t, index = start, 0.0, 0
    for k in range(1, math.floor(total / period_s + 1e-9) + 1):
        target = k * period_s
        while t < target - 1e-12 and index < len(segments):
            linear, angular, _ = segments[index]
            step = min(target, ends[index]) - t
            pose = integrate_pose(pose, Twist(linear, angular), step)
            t += step
            if t >= ends[index] - 1e-12:
                index += 1
        poses.append(pose)
    return tuple(poses)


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
            scan = sim.scan()
            image = sim.render()
            stamp = sim.now()
            frame = SensorFrame(
                stamp_s=stamp,
                scan=scan,
                image=image,
                image_stamp_s=stamp,
                pose=sim.true_pose,
                twist=Twist(),
                camera=sim.camera_model,
                extrinsic=sim.extrinsic,
                ground_truth=sim.true_pose,
                collisions=sim.collisions,
            )
            yield TruthFrame(frame, truth.truth(stamp), period_s)
            sim.sleep(period_s)
