"""Simulator scenarios: YAML files describing a room, its obstacles, objects, robot and sensors.

A scenario is validated once, here, with pydantic (unknown keys are rejected) and then by
geometric checks (textures exist, the start pose is clear of every obstacle, the goal lies in
the room). Every failure is a :class:`~lcfusion.errors.ScenarioError` naming the offending
field: ``"<file>: field 'obstacles.1.size_m': ..."`` for what pydantic rejects (worded by
:func:`~lcfusion.errors.describe_validation_error`), ``"robot.start: ..."`` for the checks.

Frames and units: the **world frame** has X east, Y north, Z up, metres; yaw angles are given
in degrees in the file (counter-clockwise from X) and exposed in radians by the helpers. The
room is the axis-aligned rectangle ``[x_min, x_max] × [y_min, y_max]``; walls stand just
outside it.

Scenarios shipped with lcfusion live in ``lcfusion/data/scenarios/`` and are addressed by
name (``"thesis_lab"``); any other argument is read as a path. :func:`dump_scenario` writes a
scenario back as YAML text.

One concern, the scenario file format (its schema, validation and loading), so the module
is longer than most.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from lcfusion.core.navigation import ControllerName
from lcfusion.core.types import FloatArray
from lcfusion.errors import ScenarioError, describe_validation_error, describe_yaml_error

__all__ = [
    "DEFAULT_SCENARIO",
    "BoxShape",
    "CameraSpec",
    "CylinderShape",
    "GoalSpec",
    "LaserSpec",
    "LightingSpec",
    "MissionSpec",
    "ObjectSpec",
    "ObstacleSpec",
    "PoseSpec",
    "RobotSpec",
    "RoomSpec",
    "Scenario",
    "TextureSpec",
    "dump_scenario",
    "footprint_distance_m",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "resolve_texture_path",
]

#: The scenario ``lcfusion demo`` runs when none is named.
DEFAULT_SCENARIO = "thesis_lab"

#: Photos bundled with scikit-image that a scenario may name as a texture.
SkimagePhoto = Literal["coffee", "chelsea", "rocket", "astronaut", "cat"]

Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
UnitLevel = Annotated[float, Field(ge=0.0, le=1.0)]
RGB = tuple[
    Annotated[float, Field(ge=0.0, le=1.0)],
    Annotated[float, Field(ge=0.0, le=1.0)],
    Annotated[float, Field(ge=0.0, le=1.0)],
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PoseSpec(_Strict):
    """A planar pose in the world frame: metres and degrees (CCW from X)."""

    x_m: float
    y_m: float
    theta_deg: float = 0.0

    @property
    def theta_rad(self) -> float:
        """Heading, radians."""
        return math.radians(self.theta_deg)


class RoomSpec(_Strict):
    """The rectangular room: its free interior and the walls around it."""

    x_min_m: float = -1.0
    x_max_m: float = 6.5
    y_min_m: float = -1.5
    y_max_m: float = 6.5
    wall_height_m: Positive = 1.2
    wall_thickness_m: Positive = 0.1
    wall_color: RGB = (0.85, 0.85, 0.8)
    floor_color: RGB = (0.45, 0.45, 0.47)

    @model_validator(mode="after")
    def _non_empty(self) -> RoomSpec:
        if self.x_max_m <= self.x_min_m or self.y_max_m <= self.y_min_m:
            msg = (
                "room must have x_max_m > x_min_m and y_max_m > y_min_m, got "
                f"x [{self.x_min_m}, {self.x_max_m}], y [{self.y_min_m}, {self.y_max_m}]"
            )
            raise ValueError(msg)
        return self


class TextureSpec(_Strict):
    """A photo on the faces of an object: a scikit-image sample or an image file.

    ``file`` is resolved relative to the scenario file's folder (or the working directory for
    a scenario given as a string). Exactly one of the two must be set.
    """

    skimage: SkimagePhoto | None = None
    file: str | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> TextureSpec:
        if (self.skimage is None) == (self.file is None):
            msg = (
                "set exactly one of 'skimage' or 'file', got "
                f"skimage={self.skimage!r}, file={self.file!r}"
            )
            raise ValueError(msg)
        return self


class BoxShape(_Strict):
    """An upright box: full extents along its own X (length), Y (width) and Z (height)."""

    shape: Literal["box"] = "box"
    size_m: tuple[Positive, Positive, Positive]


class CylinderShape(_Strict):
    """An upright cylinder."""

    shape: Literal["cylinder"]
    radius_m: Positive
    height_m: Positive


Shape = Annotated[BoxShape | CylinderShape, Field(discriminator="shape")]


class PathSpec(_Strict):
    """A solid that moves: back and forth along a polyline at a constant speed.

    The polyline runs from the solid's ``position_m`` through ``waypoints_m`` (world frame,
    metres); the solid walks it at ``speed_mps`` (m/s) from sim time 0, turns at the last
    waypoint and walks back, and so on (it keeps its yaw).
    """

    waypoints_m: tuple[tuple[float, float], ...] = Field(min_length=1)
    speed_mps: Positive


class ObstacleSpec(_Strict):
    """Something the robot must avoid: a carton box, a bin, a pillar, a walker.

    ``position_m`` is the centre of its footprint (world frame), ``yaw_deg`` its rotation
    about Z; ``texture`` (boxes only) prints a photo on its four side faces; ``path`` makes it
    move (:class:`PathSpec`; its position at sim time ``t`` is :meth:`position_at`).
    """

    name: str = ""
    position_m: tuple[float, float]
    yaw_deg: float = 0.0
    geometry: Shape
    color: RGB = (0.72, 0.55, 0.35)
    texture: TextureSpec | None = None
    path: PathSpec | None = None

    def position_at(self, t_s: float) -> tuple[float, float]:
        """The footprint's centre at sim time ``t_s`` (seconds), world frame, metres."""
        if self.path is None:
            return self.position_m
        points = np.array([self.position_m, *self.path.waypoints_m], dtype=np.float64)
        steps = np.hypot(*np.diff(points, axis=0).T)
        length = float(steps.sum())
        if length <= 0.0:
            return self.position_m
        along = (self.path.speed_mps * max(t_s, 0.0)) % (2.0 * length)
        if along > length:
            along = 2.0 * length - along
        for k, step in enumerate(steps):
            if along <= step or k == len(steps) - 1:
                f = 0.0 if step <= 0.0 else min(along / step, 1.0)
                x, y = points[k] + f * (points[k + 1] - points[k])
                return float(x), float(y)
            along -= step
        return self.position_m  # unreachable: the loop returns at the last step

    @model_validator(mode="after")
    def _texture_on_a_box(self) -> ObstacleSpec:
        if self.texture is not None and not isinstance(self.geometry, BoxShape):
            msg = "texture: photos go on the side faces of a box; this solid is a cylinder"
            raise ValueError(msg)
        return self

    @property
    def height_m(self) -> float:
        """Height above the floor, metres."""
        if isinstance(self.geometry, BoxShape):
            return self.geometry.size_m[2]
        return self.geometry.height_m


class ObjectSpec(ObstacleSpec):
    """An object of interest: an obstacle whose faces carry a photo with a known label.

    ``label`` is the ImageNet class name the detector is expected to report for it.
    """

    label: str = Field(min_length=1)
    texture: TextureSpec


class RobotSpec(_Strict):
    """A Pioneer 3-DX-sized differential-drive robot (kinematic: no wheel slip)."""

    start: PoseSpec = PoseSpec(x_m=0.0, y_m=0.0, theta_deg=0.0)
    radius_m: Positive = 0.26
    length_m: Positive = 0.455
    width_m: Positive = 0.381
    height_m: Positive = 0.237
    wheel_separation_m: Positive = 0.33
    wheel_radius_m: Positive = 0.0975


class LaserSpec(_Strict):
    """A SICK LMS200-like planar laser mounted on the robot.

    The laser frame is X forward, Y left, Z up, at ``(x_m, 0, height_m)`` in the robot frame
    (``height_m`` above the floor). Beams span ``fov_deg`` centred on X, ``resolution_deg``
    apart; ranges carry Gaussian noise of standard deviation ``noise_std_m``; a beam that hits
    nothing within ``range_max_m`` reports ``inf``.
    """

    x_m: float = 0.1
    height_m: Positive = 0.3
    fov_deg: Annotated[float, Field(gt=0.0, le=360.0)] = 180.0
    #: ≥ 0.01° (at most 36 001 beams over 360°): finer would only cost memory.
    resolution_deg: Annotated[float, Field(ge=0.01, le=10.0)] = 0.5
    range_min_m: NonNegative = 0.05
    range_max_m: Positive = 8.0
    noise_std_m: NonNegative = 0.005
    rate_hz: Positive = 30.0

    @property
    def n_beams(self) -> int:
        """Number of beams (both ends of the aperture included)."""
        return round(self.fov_deg / self.resolution_deg) + 1


class CameraSpec(_Strict):
    """A forward pinhole camera rigidly mounted relative to the laser.

    ``offset_from_laser_m`` is the camera centre in the laser frame (X forward, Y left, Z up);
    ``pitch_down_deg`` tilts the optical axis towards the floor. ``fovy_deg`` is the vertical
    field of view; pixels are square, so fx = fy = (height_px / 2) / tan(fovy / 2).
    ``antialias_samples`` is the renderer's multisampling (0 = off: software rendering is
    about twice as fast without it).
    """

    width_px: Annotated[int, Field(gt=0, le=4096)] = 640
    height_px: Annotated[int, Field(gt=0, le=4096)] = 480
    fovy_deg: Annotated[float, Field(gt=1.0, lt=170.0)] = 45.0
    offset_from_laser_m: tuple[float, float, float] = (0.0, 0.015, 0.591)
    pitch_down_deg: Annotated[float, Field(ge=-60.0, le=60.0)] = 15.0
    rate_hz: Positive = 10.0
    antialias_samples: Literal[0, 2, 4, 8] = 0


class LightingSpec(_Strict):
    """The scene's two lights, as grey levels in [0, 1] (the same for red, green and blue).

    MuJoCo's headlight sits at the rendering camera and lights whatever the camera looks at:
    ``headlight_ambient`` lights every surface evenly, ``headlight_diffuse`` lights surfaces
    facing the camera. The ceiling light is directional (parallel rays, no shadows):
    ``ceiling_diffuse`` is its strength and ``ceiling_direction`` the direction its rays travel
    in the world frame (X east, Y north, Z up; any length, normalised by MuJoCo), which must
    point downwards (negative Z). The defaults are the simulator's original lighting: a
    headlight of ambient 0.5 and diffuse 0.4, and a ceiling light of diffuse 0.4 shining
    straight down.
    """

    headlight_ambient: UnitLevel = 0.5
    headlight_diffuse: UnitLevel = 0.4
    ceiling_diffuse: UnitLevel = 0.4
    ceiling_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)

    @model_validator(mode="after")
    def _shines_down(self) -> LightingSpec:
        direction = self.ceiling_direction
        if not (all(math.isfinite(v) for v in direction) and direction[2] < 0.0):
            msg = (
                "ceiling_direction must be finite and point downwards (negative Z), got "
                f"{list(direction)}"
            )
            raise ValueError(msg)
        return self


class GoalSpec(PoseSpec):
    """The goal pose and its tolerances."""

    position_tolerance_m: Positive = 0.15
    yaw_tolerance_deg: Positive = 5.0


class MissionSpec(_Strict):
    """What the robot should do: reach ``goal``, stopping at objects of interest on the way.

    ``interest_labels`` defaults to the labels of the scenario's objects; ``dwell_s`` is how
    long the robot waits at each (sim seconds); ``time_limit_s`` ends the run. A detection
    stops the robot when its voting score is at least ``min_score`` (cumulative voting sums
    the probabilities of the three boxes, so 1.0 is a mean of 1/3) and its range at most
    ``max_detection_distance_m``. ``controller`` is the navigation controller
    (:meth:`~lcfusion.core.navigation.ControllerConfig.preset`): the reactive field by default
    here, because the map planner's paths keep clear of the boxes and, in the bundled
    ``corridor`` and ``cluttered_room``, pass the objects of interest without a stop;
    ``lcfusion`` drives on the map planner's subgoals.
    """

    goal: GoalSpec
    controller: ControllerName = "lcfusion-reactive"
    interest_labels: tuple[str, ...] | None = None
    dwell_s: NonNegative = 10.0
    time_limit_s: Positive = 120.0
    max_detection_distance_m: Positive = 2.0
    min_score: NonNegative = 1.0


class Scenario(_Strict):
    """A complete simulator scenario (see the module docstring for frames and units)."""

    name: str = Field(min_length=1)
    description: str = ""
    seed: int = 0
    room: RoomSpec = RoomSpec()
    obstacles: tuple[ObstacleSpec, ...] = ()
    objects: tuple[ObjectSpec, ...] = ()
    robot: RobotSpec = RobotSpec()
    laser: LaserSpec = LaserSpec()
    camera: CameraSpec = CameraSpec()
    lighting: LightingSpec = LightingSpec()
    mission: MissionSpec
    base_dir: str = Field(default=".", exclude=True)
    goal_given: bool = Field(default=True, exclude=True)

    @property
    def solids(self) -> tuple[ObstacleSpec, ...]:
        """Obstacles and objects together: everything the robot can collide with."""
        return (*self.obstacles, *self.objects)

    @property
    def interest_labels(self) -> tuple[str, ...]:
        """The labels the mission stops for (the objects' labels unless overridden)."""
        if self.mission.interest_labels is not None:
            return self.mission.interest_labels
        return tuple(dict.fromkeys(obj.label for obj in self.objects))


def box_corners(solid: ObstacleSpec) -> FloatArray:
    """The four floor corners of a box (4×2, world frame, metres, counter-clockwise).

    Raises:
        ScenarioError: ``solid`` is a cylinder.
    """
    if not isinstance(solid.geometry, BoxShape):
        msg = f"only a box has corners, got {solid.geometry!r}"
        raise ScenarioError(msg)
    half_x, half_y = solid.geometry.size_m[0] / 2.0, solid.geometry.size_m[1] / 2.0
    yaw = math.radians(solid.yaw_deg)
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    local = np.array([[half_x, half_y], [-half_x, half_y], [-half_x, -half_y], [half_x, -half_y]])
    corners: FloatArray = local @ rotation.T + np.asarray(solid.position_m)
    return corners


def footprint_distance_m(solid: ObstacleSpec, x_m: float, y_m: float) -> float:
    """Distance from the world point (x, y) to the floor footprint of ``solid`` (0 inside)."""
    cx, cy = solid.position_m
    if isinstance(solid.geometry, CylinderShape):
        return max(0.0, math.hypot(x_m - cx, y_m - cy) - solid.geometry.radius_m)
    yaw = math.radians(solid.yaw_deg)
    dx, dy = x_m - cx, y_m - cy
    local_x = math.cos(yaw) * dx + math.sin(yaw) * dy
    local_y = -math.sin(yaw) * dx + math.cos(yaw) * dy
    ex = max(0.0, abs(local_x) - solid.geometry.size_m[0] / 2.0)
    ey = max(0.0, abs(local_y) - solid.geometry.size_m[1] / 2.0)
    return math.hypot(ex, ey)


def _check_geometry(scenario: Scenario) -> None:
    room = scenario.room
    radius = scenario.robot.radius_m
    start = scenario.robot.start
    for field, pose in (("robot.start", start), ("mission.goal", scenario.mission.goal)):
        inside_x = room.x_min_m + radius <= pose.x_m <= room.x_max_m - radius
        inside_y = room.y_min_m + radius <= pose.y_m <= room.y_max_m - radius
        if not (inside_x and inside_y):
            msg = (
                f"{field}: ({pose.x_m}, {pose.y_m}) m is outside the room "
                f"x [{room.x_min_m}, {room.x_max_m}], y [{room.y_min_m}, {room.y_max_m}] m "
                f"(with the robot radius {radius} m)"
            )
            raise ScenarioError(msg)
    groups = (("obstacles", scenario.obstacles), ("objects", scenario.objects))
    for group, solids in groups:
        for index, solid in enumerate(solids):
            gap = footprint_distance_m(solid, start.x_m, start.y_m) - radius
            if gap < 0.0:
                msg = (
                    f"robot.start: the robot (radius {radius} m) at ({start.x_m}, {start.y_m}) "
                    f"overlaps {group}.{index} {solid.name!r} at {list(solid.position_m)} "
                    f"by {-gap:.3f} m"
                )
                raise ScenarioError(msg)


def _check_textures(scenario: Scenario) -> None:
    base = Path(scenario.base_dir)
    groups = (("obstacles", scenario.obstacles), ("objects", scenario.objects))
    for group, solids in groups:
        for index, solid in enumerate(solids):
            if solid.texture is None or solid.texture.file is None:
                continue
            path = resolve_texture_path(scenario, solid.texture)
            if not path.is_file():
                msg = (
                    f"{group}.{index}.texture.file: no image file {solid.texture.file!r} "
                    f"(looked for {path}, relative to {base})"
                )
                raise ScenarioError(msg)


def resolve_texture_path(scenario: Scenario, texture: TextureSpec) -> Path:
    """The absolute path of a file texture (relative names resolve against the scenario)."""
    if texture.file is None:
        msg = f"texture {texture!r} names no file"
        raise ScenarioError(msg)
    path = Path(texture.file).expanduser()
    return path if path.is_absolute() else (Path(scenario.base_dir) / path).resolve()


def _with_goal_at_start(data: dict[str, object]) -> dict[str, object]:
    """``data`` with its mission's goal at the robot's start when it names none."""
    mission = data.get("mission")
    if mission is None:
        mission = {}
    if not isinstance(mission, dict) or "goal" in mission:
        return data
    robot = data.get("robot")
    start = robot.get("start") if isinstance(robot, dict) else None
    goal = start if isinstance(start, dict) else PoseSpec(x_m=0.0, y_m=0.0).model_dump()
    return {**data, "mission": {**mission, "goal": goal}, "goal_given": False}


def parse_scenario(
    data: object, base_dir: Path | str = ".", source: str = "<data>", goal_optional: bool = False
) -> Scenario:
    """Validate a scenario given as plain data (the parsed YAML mapping).

    With ``goal_optional`` a scenario without ``mission`` or ``mission.goal`` is accepted (for
    evaluation, where the robot is held at its start): its goal is the start pose and its
    ``goal_given`` is ``False``.

    Raises:
        ScenarioError: naming ``source`` and every offending field.
    """
    if not isinstance(data, dict):
        msg = (
            f"a scenario must be a mapping at the top level, got {type(data).__name__} in {source}"
        )
        raise ScenarioError(msg)
    if "goal_given" in data:
        raise ScenarioError(f"{source}: field 'goal_given': unknown key")
    if goal_optional:
        data = _with_goal_at_start(data)
    try:
        scenario = Scenario.model_validate({**data, "base_dir": str(base_dir)})
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_validation_error(err)}") from err
    _check_textures(scenario)
    _check_geometry(scenario)
    return scenario


def _bundled() -> dict[str, Path]:
    folder = resources.files("lcfusion") / "data" / "scenarios"
    return {
        Path(entry.name).stem: Path(str(entry))
        for entry in folder.iterdir()
        if entry.name.endswith((".yaml", ".yml"))
    }


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with lcfusion, sorted."""
    return sorted(_bundled())


def load_scenario(
    name_or_path: str | Path = DEFAULT_SCENARIO, goal_optional: bool = False
) -> Scenario:
    """Load a bundled scenario by name, or a scenario YAML file by path.

    ``goal_optional`` accepts a scenario without a mission goal (see :func:`parse_scenario`).

    Raises:
        ScenarioError: the file is missing, is not YAML, or fails validation.
    """
    bundled = _bundled()
    key = str(name_or_path)
    path = bundled[key] if key in bundled else Path(key).expanduser()
    if not path.is_file():
        msg = (
            f"scenario {key!r} is neither a bundled scenario ({', '.join(sorted(bundled))}) "
            f"nor an existing file"
        )
        raise ScenarioError(msg)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        msg = f"scenario {path} is not valid YAML: {describe_yaml_error(err)}"
        raise ScenarioError(msg) from err
    return parse_scenario(
        data, base_dir=path.resolve().parent, source=str(path), goal_optional=goal_optional
    )


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as YAML text that :func:`parse_scenario` reads back into an equal scenario.

    Every field is written, defaults included. ``base_dir`` is not: a relative texture file
    resolves against the folder the text is loaded from (:func:`load_scenario` reads a file
    back equal up to ``base_dir``, the file's folder).
    """
    return yaml.safe_dump(
        scenario.model_dump(mode="json"),
        sort_keys=False,
        default_flow_style=None,
        allow_unicode=True,
    )
