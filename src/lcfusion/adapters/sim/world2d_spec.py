"""2D world files (YAML) for the kinematic simulator: a room, obstacles, objects, the start.

The defaults are the reference thesis' proof of concept: an 8 × 8 m room, three carton-box
obstacles between the origin and the goal (5, 5.2), and a carton (the object of interest)
beside the way. Frames: world X/Y in metres; angles in the file are degrees (CCW from X).
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lcfusion.adapters.sim.kinematic2d import LabelledObject, World2D
from lcfusion.core.types import Pose2D
from lcfusion.errors import ConfigError, describe_validation_error, describe_yaml_error

__all__ = ["LabelledObjectSpec", "World2DSpec", "load_world_spec"]


class LabelledObjectSpec(BaseModel):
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
    objects: tuple[LabelledObjectSpec, ...] = (
        LabelledObjectSpec(label="carton", x_m=3.0, y_m=2.2),
    )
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

    def blocked_at(self, x_m: float, y_m: float) -> str | None:
        """Why the robot's disc cannot stand at ``(x_m, y_m)`` (world frame, metres), or
        ``None`` where it fits: outside the room, or overlapping a box, circle or object."""
        r = self.robot_radius_m
        if self.room is not None:
            x0, y0, x1, y1 = self.room
            if not (x0 + r <= x_m <= x1 - r and y0 + r <= y_m <= y1 - r):
                return f"outside the room [{x0}, {y0}, {x1}, {y1}] (less the robot's {r} m)"
        for cx, cy, w, h, yaw_deg in self.boxes:
            c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
            u = c * (x_m - cx) + s * (y_m - cy)
            v = -s * (x_m - cx) + c * (y_m - cy)
            if abs(u) < w / 2 + r and abs(v) < h / 2 + r:
                return f"within the robot's {r} m of the box at ({cx}, {cy})"
        discs = [(x, y, rad, "circle") for x, y, rad in self.circles]
        discs += [(o.x_m, o.y_m, o.radius_m, f"object '{o.label}'") for o in self.objects]
        for x, y, radius, what in discs:
            if math.hypot(x_m - x, y_m - y) < radius + r:
                return f"within the robot's {r} m of the {what} at ({x}, {y})"
        return None

    def start_pose(self) -> Pose2D:
        """The start pose (radians)."""
        x, y, theta_deg = self.start
        return Pose2D(x, y, math.radians(theta_deg))


def load_world_spec(path: Path) -> World2DSpec:
    """Read and validate a world YAML file (an empty file gives the defaults).

    Raises:
        ConfigError: the file cannot be read, is not YAML, or fails validation; the message
            names the file and every offending field.
    """
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"cannot read world file {path}: {err.strerror or err}") from err
    except yaml.YAMLError as err:
        raise ConfigError(
            f"world file {path} is not valid YAML: {describe_yaml_error(err)}"
        ) from err
    try:
        return World2DSpec.model_validate(raw if raw is not None else {})
    except ValidationError as err:
        raise ConfigError(f"invalid world file {path}: {describe_validation_error(err)}") from err
