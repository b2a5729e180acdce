"""The navigate-and-interact mission in the 2D kinematic simulator, with plots and logs.

The default world is the reference thesis' proof of concept: start at the origin, goal
(5, 5.2, 15°), carton-box obstacles between, and an object of interest beside the way.
Another world can be given as a YAML file
(:class:`~lcfusion.adapters.sim.world2d_spec.World2DSpec`); ``lcfusion.app.bootstrap`` builds
the simulator and the oracle detector of a world. Outputs in ``out_dir``:
``trajectory.csv``, ``path.png``, ``pose_vs_time.png``, ``velocity_vs_time.png``,
``stop_<k>.png`` (a top-down snapshot at each stop) and ``summary.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from lcfusion.adapters.formats.folders import output_folder
from lcfusion.adapters.render import plot_map, plot_mission
from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim
from lcfusion.adapters.sim.maps import world2d_map
from lcfusion.app.mission import (
    InterestConfig,
    MissionConfig,
    MissionResult,
    run_mission,
    write_trajectory_csv,
)
from lcfusion.core.frames import SensorFrame
from lcfusion.core.navigation import ControllerConfig, ControllerName
from lcfusion.core.ports import FrameDetector
from lcfusion.core.types import Detection, Pose2D
from lcfusion.core.world_map import MapMarker

__all__ = ["FIGURES", "run_navigate_2d"]

#: The mission's figures: map, pose and velocity (their names are in the README and docs).
FIGURES = ("path.png", "pose_vs_time.png", "velocity_vs_time.png")


def run_navigate_2d(
    out_dir: Path,
    sim: Kinematic2DSim,
    detector: FrameDetector,
    goal: tuple[float, float, float] = (5.0, 5.2, math.radians(15.0)),
    controller: ControllerName = "lcfusion",
    interest: InterestConfig | None = None,
    timeout_s: float = 300.0,
) -> MissionResult:
    """Run the mission in the 2D simulator and write plots, ``trajectory.csv`` and a summary.

    Args:
        out_dir: output folder (created).
        sim: the simulator (source, base and clock), at its start pose; its world and robot
            radius are the mission's.
        detector: what finds the objects of interest (the simulator's oracle).
        goal: ``(x_m, y_m, theta_rad)`` in the world frame.
        controller: ``"lcfusion"`` (default: the map planner's subgoals for the field),
            ``"lcfusion-reactive"`` (the field alone) or ``"thesis"``.
        interest: the stop rule; by default every label, score ≥ 0.5, within 1.5 m, 10 s.
        timeout_s: mission time limit, seconds of simulated time.

    Raises:
        FormatError: the output folder cannot be created.
    """
    world = world2d_map(sim.world)
    start = sim.pose
    base = ControllerConfig.preset(controller)
    config = MissionConfig(
        goal=goal,
        controller=base.model_copy(
            update={
                "potential": base.potential.model_copy(
                    update={"robot_radius_m": sim.robot_radius_m}
                )
            }
        ),
        interest=interest if interest is not None else InterestConfig(),
        timeout_s=timeout_s,
    )
    output_folder(out_dir)
    goal_pose = Pose2D(*goal)

    def capture(frame: SensorFrame, detection: Detection, index: int) -> str:
        pose = frame.pose if frame.pose is not None else sim.pose
        path = plot_map(
            out_dir / f"stop_{index}.png",
            world,
            {},
            start,
            goal_pose,
            stops=[MapMarker(pose.x_m, pose.y_m, detection.label)],
            title=f"stop {index}: {detection.label} ({detection.score:.2f}) at "
            f"{detection.distance_m:.2f} m",
        )
        return str(path)

    result = run_mission(sim, sim, sim, config, detector=detector, capture=capture)
    write_trajectory_csv(out_dir / "trajectory.csv", result.trajectory)
    plot_mission(
        out_dir,
        FIGURES,
        world,
        result.trajectory,
        start,
        goal_pose,
        stops=result.stops,
        title="Path",
    )
    final = result.final_pose
    summary = {
        "goal_reached": result.goal_reached,
        "final_pose": None if final is None else [final.x_m, final.y_m, final.theta_rad],
        "stops": [
            {
                "label": s.label,
                "t_start": round(s.t_start, 3),
                "t_end": round(s.t_end, 3),
                "distance_m": round(s.distance_m, 3),
                "image": s.image,
            }
            for s in result.stops
        ],
        "collisions": result.collisions,
        "sim_seconds": round(result.sim_seconds, 3),
        "end_reason": result.end_reason,
        "controller": controller,
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return result
