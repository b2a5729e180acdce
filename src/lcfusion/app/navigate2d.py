"""The navigate-and-interact mission in the 2D kinematic simulator, with plots and logs.

The default world is the reference thesis' proof of concept: start at the origin, goal
(5, 5.2, 15°), carton-box obstacles between, and an object of interest beside the way.
Another world can be given as a YAML file (:class:`World2DSpec`). Outputs in ``out_dir``:
``trajectory.csv``, ``path.png``, ``pose_vs_time.png``, ``velocity_vs_time.png``,
``stop_<k>.png`` (a top-down snapshot at each stop) and ``summary.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lcfusion.adapters.render_nav import plot_mission, plot_paths
from lcfusion.adapters.sim.kinematic2d import (
    Kinematic2DSim,
    LabelledObject,
    LaserSpec,
    OracleDetector,
    World2D,
)
from lcfusion.app.mission import (
    DetectionLike,
    InterestConfig,
    MissionConfig,
    MissionResult,
    run_mission,
    write_trajectory_csv,
)
from lcfusion.core.navigation import ControllerConfig
from lcfusion.core.types import Pose2D, SensorFrame
from lcfusion.errors import ConfigError

__all__ = ["ObjectSpec", "World2DSpec", "load_world_spec", "run_navigate_2d"]


class ObjectSpec(BaseModel):
    """An object of interest: label, centre (metres) and radius (metres)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    label: str
    x_m: float
    y_m: float
    radius_m: float = Field(default=0.2, gt=0.0)


class World2DSpec(BaseModel):
    """A 2D world file (YAML): a room, obstacles, objects of interest and the start pose.

    Attributes:
        room: ``[x_min, y_min, x_max, y_max]`` of the walls, metres, or ``None``.
        boxes: ``[cx, cy, width, height, yaw_deg]`` each, metres and degrees.
        circles: ``[x, y, radius]`` each, metres.
        objects: objects of interest (also obstacles).
        start: ``[x, y, theta_deg]`` of the robot, metres and degrees.
        robot_radius_m: the robot's disc, metres (Pioneer 3-DX: 0.30).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    room: tuple[float, float, float, float] | None = (-1.5, -1.5, 6.5, 6.5)
    boxes: tuple[tuple[float, float, float, float, float], ...] = (
        (1.4, 1.6, 0.5, 0.5, 0.0),
        (2.2, 3.6, 0.5, 0.5, 0.0),
        (3.8, 3.7, 0.6, 0.4, 17.0),
    )
    circles: tuple[tuple[float, float, float], ...] = ()
    objects: tuple[ObjectSpec, ...] = (ObjectSpec(label="carton", x_m=3.0, y_m=2.2),)
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    robot_radius_m: float = Field(default=0.30, gt=0.0)

    def build(self) -> World2D:
        """The :class:`World2D` this spec describes."""
        boxes = [(cx, cy, w, h, math.radians(yaw)) for cx, cy, w, h, yaw in self.boxes]
        objects = [LabelledObject(o.label, o.x_m, o.y_m, o.radius_m) for o in self.objects]
        walls: list[tuple[float, float, float, float]] = []
        if self.room is not None:
            x0, y0, x1, y1 = self.room
            walls = [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
        return World2D.from_shapes(self.circles, boxes, walls, objects)

    def start_pose(self) -> Pose2D:
        """The start pose (radians)."""
        x, y, theta_deg = self.start
        return Pose2D(x, y, math.radians(theta_deg))


def load_world_spec(path: Path) -> World2DSpec:
    """Read and validate a world YAML file; errors name the file and the field."""
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"cannot read world file {path}: {err}") from err
    try:
        return World2DSpec.model_validate(raw if raw is not None else {})
    except ValidationError as err:
        raise ConfigError(f"invalid world file {path}: {err}") from err


def run_navigate_2d(
    out_dir: Path,
    goal: tuple[float, float, float] = (5.0, 5.2, math.radians(15.0)),
    spec: World2DSpec | None = None,
    controller: Literal["lcfusion", "thesis"] = "lcfusion",
    interest: InterestConfig | None = None,
    timeout_s: float = 300.0,
) -> MissionResult:
    """Run the mission in the 2D simulator and write plots, ``trajectory.csv`` and a summary.

    Args:
        out_dir: output folder (created).
        goal: ``(x_m, y_m, theta_rad)`` in the world frame.
        spec: the world; the thesis' proof of concept by default.
        controller: ``"lcfusion"`` (default) or ``"thesis"``.
        interest: the stop rule; by default every label, score ≥ 0.5, within 1.5 m, 10 s.
        timeout_s: mission time limit, seconds of simulated time.
    """
    spec = spec if spec is not None else World2DSpec()
    world = spec.build()
    start = spec.start_pose()
    sim = Kinematic2DSim(
        world, start=start, robot_radius_m=spec.robot_radius_m, laser=LaserSpec(), seed=0
    )
    base = ControllerConfig() if controller == "lcfusion" else ControllerConfig.thesis()
    config = MissionConfig(
        goal=goal,
        controller=base.model_copy(
            update={
                "potential": base.potential.model_copy(
                    update={"robot_radius_m": spec.robot_radius_m}
                )
            }
        ),
        interest=interest if interest is not None else InterestConfig(),
        timeout_s=timeout_s,
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    goal_pose = Pose2D(*goal)
    log: list[Pose2D] = []

    def capture(frame: SensorFrame, detection: DetectionLike, index: int) -> str:
        pose = frame.pose if frame.pose is not None else sim.pose
        path = plot_paths(
            out_dir / f"stop_{index}.png",
            world,
            {},
            start,
            goal_pose,
            stops=[pose],
            title=f"stop {index}: {detection.label} ({detection.score:.2f}) at "
            f"{detection.distance_m:.2f} m",
            robot_radius_m=None,
        )
        log.append(pose)
        return str(path)

    result = run_mission(sim, sim, sim, config, detector=OracleDetector(sim), capture=capture)
    write_trajectory_csv(out_dir / "trajectory.csv", result.trajectory)
    plot_mission(out_dir, world, result.trajectory, start, goal_pose, log)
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
