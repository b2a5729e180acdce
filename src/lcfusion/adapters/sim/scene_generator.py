"""Seeded, deterministic simulator scenes for evaluating the detector against ground truth.

:func:`generate_scene` draws scene ``index`` of a ``seed``: a rectangular room holding boxes
printed with real ImageNet photos (``objects``, labelled with the photo's class) and plain
distractors (``obstacles``: boxes and cylinders of assorted colours, no label), the robot
poses to take camera frames from, and a lighting setting. The random generator is seeded
from ``(seed, index)`` alone, so scene ``i`` is the same however many scenes are generated.

A scene is **static** (the robot stands at 3–4 poses, each heading at one of the solids
within ``facing_tolerance_deg``) or **drive** (the robot starts at one pose and drives a
few constant-velocity segments whose swept path stays clear of every solid and inside the
room); the two modes alternate with ``seed + index``. Solids are placed at a distance and
bearing from a robot pose (a static pose, or a sample of the drive path), across and beyond
the camera's horizontal field of view; in some scenes one solid stands partly behind
another along a line of sight from the first pose (partial occlusion). Every solid keeps
``gap_m`` from the others and the walls and ``clearance_m`` from the robot's disc at every
pose and drive-path sample. Every scene has at least one solid wholly outside the camera's
view from one of its poses.

The photos come from a catalogue folder of files named
``<WordNet id>_<ImageNet class name with underscores>.JPEG`` (:func:`load_photo_catalogue`),
or from scikit-image's coffee photo (``espresso``) where no such folder exists
(:func:`fallback_catalogue`).

Frames and units: the world frame of :mod:`lcfusion.adapters.sim.scenario` (X east, Y north,
metres); poses are :class:`~lcfusion.core.types.Pose2D` (radians); the room is centred on the
world origin.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lcfusion.adapters.classifiers.catalog import imagenet_labels
from lcfusion.adapters.sim.scenario import (
    BoxShape,
    CameraSpec,
    CylinderShape,
    LaserSpec,
    LightingSpec,
    ObjectSpec,
    ObstacleSpec,
    PathSpec,
    RobotSpec,
    Scenario,
    TextureSpec,
    box_corners,
    dump_scenario,
    footprint_distance_m,
    parse_scenario,
)
from lcfusion.core.navigation.kinematics import integrate_pose, wrap_angle
from lcfusion.core.types import FloatArray, Pose2D, Twist
from lcfusion.errors import ScenarioError

__all__ = [
    "LIGHTINGS",
    "CataloguePhoto",
    "DriveSegment",
    "EvalScene",
    "SceneConfig",
    "SceneMode",
    "default_catalogue",
    "default_catalogue_folder",
    "drive_path",
    "dump_scenario",
    "fallback_catalogue",
    "generate_scene",
    "generate_scenes",
    "horizontal_fov_rad",
    "load_photo_catalogue",
]

SceneMode = Literal["static", "drive"]

#: The named lighting settings a scene draws from; ``"default"`` is the simulator's own.
LIGHTINGS: Mapping[str, LightingSpec] = MappingProxyType(
    {
        "default": LightingSpec(),
        "dim": LightingSpec(headlight_ambient=0.15, headlight_diffuse=0.2, ceiling_diffuse=0.15),
        "bright": LightingSpec(headlight_ambient=0.7, headlight_diffuse=0.5, ceiling_diffuse=0.6),
        "side": LightingSpec(
            headlight_ambient=0.3,
            headlight_diffuse=0.3,
            ceiling_diffuse=0.7,
            ceiling_direction=(0.8, 0.3, -0.5),
        ),
    }
)

#: A catalogue file's stem: the WordNet id, an underscore, the class name with underscores.
_PHOTO_STEM = re.compile(r"(n\d{8})_(.+)")
_PHOTO_SUFFIXES = (".jpeg", ".jpg", ".png")
#: The catalogue folder, relative to the folder above the working directory or the repository.
_CATALOGUE_PARTS = ("shared", "data", "objects")

#: Draws per solid (or drive path, or static pose) before it is given up.
_MAX_TRIES = 100
#: Whole layouts drawn before :func:`generate_scene` gives up.
_MAX_LAYOUTS = 50

#: Colours of the distractors (RGB in [0, 1]): carton, grey, bin green, blue, red, white,
#: black, yellow.
_DISTRACTOR_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.72, 0.55, 0.35),
    (0.6, 0.6, 0.62),
    (0.2, 0.45, 0.25),
    (0.2, 0.3, 0.7),
    (0.75, 0.15, 0.12),
    (0.92, 0.92, 0.9),
    (0.12, 0.12, 0.12),
    (0.9, 0.78, 0.2),
)

NonNegative = Annotated[float, Field(ge=0.0)]
Positive = Annotated[float, Field(gt=0.0)]
Share = Annotated[float, Field(ge=0.0, le=1.0)]


@dataclass(frozen=True)
class CataloguePhoto:
    """A photo of one ImageNet class, to print on the side faces of a box.

    Attributes:
        label: the ImageNet class name (a line of ``lcfusion/data/imagenet_classes.txt``).
        wordnet_id: the class's WordNet id, e.g. ``"n07920052"``.
        texture: the photo as a scenario texture: an absolute file path or a scikit-image
            sample.
    """

    label: str
    wordnet_id: str
    texture: TextureSpec


@dataclass(frozen=True)
class DriveSegment:
    """A constant body-frame velocity held for a while (m/s forward, rad/s CCW, seconds)."""

    linear_mps: float
    angular_radps: float
    duration_s: float

    @property
    def twist(self) -> Twist:
        """The segment's velocity command."""
        return Twist(self.linear_mps, self.angular_radps)


@dataclass(frozen=True)
class EvalScene:
    """A generated scene: the scenario and how the robot takes its frames in it.

    Attributes:
        scenario: the validated scenario (its ``robot.start`` and ``mission.goal`` are
            ``poses[0]``).
        mode: ``"static"`` (take ``frames_per_pose`` camera frames at each of ``poses``) or
            ``"drive"`` (start at ``poses[0]`` and hold each of ``drive`` in turn).
        poses: robot poses, world frame (metres, radians): 3–4 in a static scene, the start
            pose in a drive scene.
        drive: the drive's segments (empty in a static scene).
        lighting_name: the key of :data:`LIGHTINGS` the scenario's lighting is.
        frames_per_pose: camera frames to take at each static pose.
    """

    scenario: Scenario
    mode: SceneMode
    poses: tuple[Pose2D, ...]
    drive: tuple[DriveSegment, ...]
    lighting_name: str
    frames_per_pose: int


class SceneConfig(BaseModel):
    """How :func:`generate_scene` draws a scene. Ranges are ``(min, max)``, both included.

    Attributes:
        room_size_m: the room's free interior along X and Y, metres, centred on the origin
            (the default 14 m × 14 m keeps every wall within the laser's 8 m of its centre).
        solids: number of solids per scene (photo boxes and distractors together).
        distractor_share: chance that a solid is an unlabelled distractor; every scene keeps
            at least one photo box.
        distance_m: distance from the robot pose a solid is placed from to the solid's
            footprint centre, metres.
        max_bearing_deg: solids are placed at bearings up to this far either side of that
            pose's heading, degrees (the camera sees about ±29°, the laser ±90°).
        facing_tolerance_deg: each static pose (and a drive's start) heads at one solid
            within this many degrees.
        box_side_m: length and width of a box's footprint, metres.
        cylinder_radius_m: radius of a cylindrical distractor, metres.
        height_m: height of boxes and cylinders, metres (above the laser's 0.3 m plane).
        cylinder_share: chance that a distractor is a cylinder rather than a box.
        gap_m: smallest clear gap between two solids' footprints, and between a solid and a
            wall, metres.
        clearance_m: smallest clear gap between the robot's disc and a solid at every static
            pose and drive-path sample, metres.
        occlusion_share: chance that a scene places a solid partly behind another, as seen
            from its first pose.
        static_poses: number of poses in a static scene.
        pose_spacing_m: smallest distance between two static poses, metres.
        pose_margin_m: smallest distance from a static pose or a drive's start to a wall,
            metres.
        frames_per_pose: camera frames to take at each static pose.
        drive_duration_s: total duration of a drive, seconds.
        drive_segments: number of constant-velocity segments of a drive.
        drive_speed_mps: forward speed of a drive segment, m/s.
        max_turn_rate_radps: largest turn rate of a drive segment, rad/s (either sign).
        path_step_s: time between the drive-path samples checked for clearance, seconds.
        lightings: the :data:`LIGHTINGS` a scene draws its lighting from, uniformly.
        walkers: number of walkers per scene: person-sized cylinders (no ImageNet label)
            that walk back and forth along a straight line starting in front of one of the
            robot's poses, never within ``clearance_m`` of the robot or of a solid. They are
            drawn after everything else, so a scene with walkers is the scene without them
            plus them.
        walker_speed_mps: a walker's speed, m/s.
        walker_radius_m: a walker's radius, metres (its height is 1.7 m).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    room_size_m: tuple[Positive, Positive] = (14.0, 14.0)
    solids: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] = (3, 10)
    distractor_share: Share = 1.0 / 3.0
    distance_m: tuple[Positive, Positive] = (0.5, 6.0)
    max_bearing_deg: Annotated[float, Field(gt=0.0, le=180.0)] = 100.0
    facing_tolerance_deg: Annotated[float, Field(ge=0.0, le=90.0)] = 20.0
    box_side_m: tuple[Positive, Positive] = (0.25, 0.9)
    cylinder_radius_m: tuple[Positive, Positive] = (0.1, 0.35)
    height_m: tuple[Positive, Positive] = (0.4, 1.2)
    cylinder_share: Share = 0.5
    gap_m: NonNegative = 0.1
    clearance_m: NonNegative = 0.1
    occlusion_share: Share = 0.5
    static_poses: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] = (3, 4)
    pose_spacing_m: NonNegative = 1.5
    pose_margin_m: NonNegative = 1.0
    frames_per_pose: Annotated[int, Field(ge=1)] = 5
    drive_duration_s: tuple[Positive, Positive] = (6.0, 10.0)
    drive_segments: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] = (2, 4)
    drive_speed_mps: tuple[Positive, Positive] = (0.15, 0.4)
    max_turn_rate_radps: NonNegative = 0.35
    path_step_s: Positive = 0.05
    lightings: tuple[str, ...] = tuple(LIGHTINGS)
    walkers: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]] = (0, 0)
    walker_speed_mps: tuple[Positive, Positive] = (0.4, 1.0)
    walker_radius_m: tuple[Positive, Positive] = (0.18, 0.25)

    @model_validator(mode="after")
    def _consistent(self) -> SceneConfig:
        ranges: dict[str, tuple[float, float]] = {
            "solids": self.solids,
            "distance_m": self.distance_m,
            "box_side_m": self.box_side_m,
            "cylinder_radius_m": self.cylinder_radius_m,
            "height_m": self.height_m,
            "static_poses": self.static_poses,
            "drive_duration_s": self.drive_duration_s,
            "drive_segments": self.drive_segments,
            "drive_speed_mps": self.drive_speed_mps,
            "walkers": self.walkers,
            "walker_speed_mps": self.walker_speed_mps,
            "walker_radius_m": self.walker_radius_m,
        }
        for name, (low, high) in ranges.items():
            if low > high:
                msg = f"{name} must be (min, max) with min <= max, got ({low}, {high})"
                raise ValueError(msg)
        laser_height = LaserSpec().height_m
        if self.height_m[0] <= laser_height:
            msg = (
                f"height_m must start above the laser plane ({laser_height} m) so the laser "
                f"sees every solid, got {self.height_m}"
            )
            raise ValueError(msg)
        unknown = [name for name in self.lightings if name not in LIGHTINGS]
        if not self.lightings or unknown:
            msg = f"lightings must name some of {sorted(LIGHTINGS)}, got {list(self.lightings)}"
            raise ValueError(msg)
        return self


_DEFAULT_CONFIG = SceneConfig()


def load_photo_catalogue(folder: Path | str) -> tuple[CataloguePhoto, ...]:
    """The photos of ``folder`` (``*.JPEG``, ``*.jpg``, ``*.png``), sorted by file name.

    Each file is named ``<WordNet id>_<ImageNet class name with underscores>.<suffix>``; its
    label is the class name with the underscores read as spaces, which must be one of the
    1000 ImageNet class names. Other files (a ``SOURCE.md``) are ignored.

    Raises:
        ScenarioError: the folder is missing or holds no photo, or a photo's name does not
            map to an ImageNet class (the message names the file).
    """
    root = Path(folder).expanduser()
    if not root.is_dir():
        msg = f"photo catalogue {root} is not a folder"
        raise ScenarioError(msg)
    files = sorted(
        (p for p in root.iterdir() if p.is_file() and p.suffix.lower() in _PHOTO_SUFFIXES),
        key=lambda p: p.name,
    )
    if not files:
        msg = f"photo catalogue {root} holds no photo ({', '.join(_PHOTO_SUFFIXES)})"
        raise ScenarioError(msg)
    classes = frozenset(imagenet_labels())
    photos = []
    for path in files:
        match = _PHOTO_STEM.fullmatch(path.stem)
        if match is None:
            msg = (
                f"photo {path.name!r} in {root} is not named '<WordNet id>_<ImageNet class>"
                f"{path.suffix}' (e.g. 'n07920052_espresso.JPEG')"
            )
            raise ScenarioError(msg)
        label = match.group(2).replace("_", " ")
        if label not in classes:
            msg = (
                f"photo {path.name!r} in {root}: {label!r} is not an ImageNet class name "
                "(lcfusion/data/imagenet_classes.txt)"
            )
            raise ScenarioError(msg)
        photos.append(CataloguePhoto(label, match.group(1), TextureSpec(file=str(path.resolve()))))
    return tuple(photos)


def default_catalogue_folder() -> Path | None:
    """The folder of real ImageNet photos, or ``None`` when this machine has none.

    Looks for ``../shared/data/objects`` relative to the working directory, then relative to
    the repository root above the installed package.
    """
    repository = Path(__file__).resolve().parents[4]
    for base in (Path.cwd().parent, repository.parent):
        folder = base.joinpath(*_CATALOGUE_PARTS)
        if folder.is_dir():
            return folder.resolve()
    return None


def fallback_catalogue() -> tuple[CataloguePhoto, ...]:
    """A one-photo catalogue: scikit-image's coffee photo, labelled espresso."""
    return (CataloguePhoto("espresso", "n07920052", TextureSpec(skimage="coffee")),)


def default_catalogue() -> tuple[CataloguePhoto, ...]:
    """The real photos of :func:`default_catalogue_folder`, else :func:`fallback_catalogue`."""
    folder = default_catalogue_folder()
    return fallback_catalogue() if folder is None else load_photo_catalogue(folder)


def horizontal_fov_rad(camera: CameraSpec) -> float:
    """The camera's full horizontal field of view, radians (square pixels, from ``fovy``).

    tan(hfov / 2) = (W / H) · tan(fovy / 2): 640 × 480 at fovy 45° gives ≈ 57.8°.
    """
    half_fovy = math.radians(camera.fovy_deg) / 2.0
    return 2.0 * math.atan(camera.width_px / camera.height_px * math.tan(half_fovy))


def drive_path(start: Pose2D, drive: Sequence[DriveSegment], step_s: float) -> tuple[Pose2D, ...]:
    """The robot's poses at t = 0, T, 2T, … along ``drive`` from ``start`` (world frame).

    T is ``step_s``; the pose at t is where the exact constant-velocity updates
    (:func:`~lcfusion.core.navigation.kinematics.integrate_pose`, across segment ends) put the
    robot after min(t, total duration) — the robot stands at the end once the drive is over —
    for every t up to the first tick at or after the end, so the end pose comes last. The same
    samples serve the clearance check (every point of the path lies within T of one) and the
    evaluation's frames, one per camera period.

    Raises:
        ScenarioError: ``step_s`` is not positive and finite.
    """
    if not (step_s > 0.0 and math.isfinite(step_s)):
        msg = f"step_s must be positive, got {step_s}"
        raise ScenarioError(msg)
    ends = list(itertools.accumulate(segment.duration_s for segment in drive))
    total = ends[-1] if ends else 0.0
    poses = [start]
    pose, t, index = start, 0.0, 0
    for k in range(1, math.ceil(total / step_s - 1e-9) + 1):
        target = min(k * step_s, total)
        while t < target - 1e-12 and index < len(drive):
            step = min(target, ends[index]) - t
            pose = integrate_pose(pose, drive[index].twist, step)
            t += step
            if t >= ends[index] - 1e-12:
                index += 1
        poses.append(pose)
    return tuple(poses)


@dataclass(frozen=True)
class _Room:
    x_min: float
    x_max: float
    y_min: float
    y_max: float


@dataclass(frozen=True)
class _Layout:
    poses: tuple[Pose2D, ...]
    drive: tuple[DriveSegment, ...]
    obstacles: tuple[ObstacleSpec, ...]
    objects: tuple[ObjectSpec, ...]


def _bounding_radius_m(solid: ObstacleSpec) -> float:
    if isinstance(solid.geometry, CylinderShape):
        return solid.geometry.radius_m
    return math.hypot(solid.geometry.size_m[0], solid.geometry.size_m[1]) / 2.0


def _boxes_separated(a: FloatArray, b: FloatArray) -> bool:
    """Whether two convex polygons are disjoint (separating axis theorem)."""
    for polygon in (a, b):
        edges = np.roll(polygon, -1, axis=0) - polygon
        for normal in np.stack([-edges[:, 1], edges[:, 0]], axis=1):
            pa, pb = a @ normal, b @ normal
            if pa.max() < pb.min() or pb.max() < pa.min():
                return True
    return False


def _gap_m(a: ObstacleSpec, b: ObstacleSpec) -> float:
    """Clear distance between two footprints, metres; 0 when they touch or overlap."""
    if isinstance(a.geometry, CylinderShape) and isinstance(b.geometry, CylinderShape):
        centres = math.dist(a.position_m, b.position_m)
        return max(0.0, centres - a.geometry.radius_m - b.geometry.radius_m)
    if isinstance(a.geometry, CylinderShape):
        a, b = b, a
    if isinstance(b.geometry, CylinderShape):
        return max(0.0, footprint_distance_m(a, *b.position_m) - b.geometry.radius_m)
    corners_a, corners_b = box_corners(a), box_corners(b)
    if not _boxes_separated(corners_a, corners_b):
        return 0.0
    pairs = [(b, corners_a), (a, corners_b)]
    return min(
        footprint_distance_m(solid, float(x), float(y))
        for solid, corners in pairs
        for x, y in corners
    )


def _inside_room(solid: ObstacleSpec, room: _Room, gap_m: float) -> bool:
    if isinstance(solid.geometry, CylinderShape):
        points = np.array([solid.position_m])
        reach = solid.geometry.radius_m + gap_m
    else:
        points = box_corners(solid)
        reach = gap_m
    return bool(
        points[:, 0].min() - reach >= room.x_min
        and points[:, 0].max() + reach <= room.x_max
        and points[:, 1].min() - reach >= room.y_min
        and points[:, 1].max() + reach <= room.y_max
    )


def _bearing_span_rad(solid: ObstacleSpec, pose: Pose2D) -> tuple[float, float]:
    """Smallest and largest bearing of the footprint from ``pose``, relative to its heading.

    Radians, counter-clockwise; the centre's bearing is wrapped to [−π, π) and the span is
    measured around it, so it may reach past ±π. The pose must lie outside the footprint.
    """
    cx, cy = solid.position_m
    centre = wrap_angle(math.atan2(cy - pose.y_m, cx - pose.x_m) - pose.theta_rad)
    if isinstance(solid.geometry, CylinderShape):
        distance = math.hypot(cx - pose.x_m, cy - pose.y_m)
        half = math.asin(min(1.0, solid.geometry.radius_m / distance))
        return centre - half, centre + half
    offsets = [
        wrap_angle(math.atan2(y - pose.y_m, x - pose.x_m) - pose.theta_rad - centre)
        for x, y in box_corners(solid)
    ]
    return centre + min(offsets), centre + max(offsets)


def _out_of_view(solid: ObstacleSpec, pose: Pose2D, half_fov_rad: float) -> bool:
    low, high = _bearing_span_rad(solid, pose)
    return low > half_fov_rad or high < -half_fov_rad


def _partly_hides(front: ObstacleSpec, back: ObstacleSpec, pose: Pose2D) -> bool:
    """Whether ``front`` hides between 20 % and 80 % of ``back``'s bearing span from ``pose``."""
    front_low, front_high = _bearing_span_rad(front, pose)
    back_low, back_high = _bearing_span_rad(back, pose)
    overlap = min(front_high, back_high) - max(front_low, back_low)
    return 0.2 * (back_high - back_low) <= overlap <= 0.8 * (back_high - back_low)


class _Placer:
    """Draws solids one at a time and keeps those that fit the room and the robot's poses."""

    def __init__(
        self,
        rng: np.random.Generator,
        config: SceneConfig,
        room: _Room,
        keep_clear: tuple[Pose2D, ...],
        catalogue: Sequence[CataloguePhoto],
    ) -> None:
        self._rng = rng
        self._config = config
        self._room = room
        self._keep_clear = keep_clear
        self._robot_gap_m = RobotSpec().radius_m + config.clearance_m
        self._catalogue = catalogue
        self._photo_order = [int(i) for i in rng.permutation(len(catalogue))]
        self.placed: list[ObstacleSpec] = []

    def _solid(self, labelled: bool, x_m: float, y_m: float) -> ObstacleSpec:
        rng, config = self._rng, self._config
        height = round(float(rng.uniform(*config.height_m)), 3)
        position = (round(x_m, 3), round(y_m, 3))
        yaw = round(float(rng.uniform(0.0, 180.0)), 1)
        if labelled:
            photo = self._catalogue[self._photo_order[len(self.placed) % len(self._catalogue)]]
            return ObjectSpec(
                name=f"photo_{len(self.placed)}_{photo.label.replace(' ', '_')}",
                label=photo.label,
                position_m=position,
                yaw_deg=yaw,
                geometry=self._box(height),
                texture=photo.texture,
            )
        colour = _DISTRACTOR_COLOURS[int(rng.integers(len(_DISTRACTOR_COLOURS)))]
        geometry: BoxShape | CylinderShape
        if rng.random() < config.cylinder_share:
            radius = round(float(rng.uniform(*config.cylinder_radius_m)), 3)
            geometry = CylinderShape(shape="cylinder", radius_m=radius, height_m=height)
            yaw = 0.0
        else:
            geometry = self._box(height)
        return ObstacleSpec(
            name=f"distractor_{len(self.placed)}",
            position_m=position,
            yaw_deg=yaw,
            geometry=geometry,
            color=colour,
        )

    def _box(self, height_m: float) -> BoxShape:
        low, high = self._config.box_side_m
        length, width = (round(float(v), 3) for v in self._rng.uniform(low, high, 2))
        return BoxShape(size_m=(length, width, height_m))

    def _fits(self, solid: ObstacleSpec) -> bool:
        config = self._config
        return (
            _inside_room(solid, self._room, config.gap_m)
            and all(
                footprint_distance_m(solid, pose.x_m, pose.y_m) >= self._robot_gap_m
                for pose in self._keep_clear
            )
            and all(_gap_m(solid, other) >= config.gap_m for other in self.placed)
        )

    def place_around(self, anchor: Pose2D, max_bearing_rad: float, labelled: bool) -> bool:
        """Place a solid at a drawn distance and bearing (within ±max_bearing) from ``anchor``."""
        for _ in range(_MAX_TRIES):
            distance = float(self._rng.uniform(*self._config.distance_m))
            bearing = anchor.theta_rad + float(self._rng.uniform(-max_bearing_rad, max_bearing_rad))
            x = anchor.x_m + distance * math.cos(bearing)
            y = anchor.y_m + distance * math.sin(bearing)
            solid = self._solid(labelled, x, y)
            if self._fits(solid):
                self.placed.append(solid)
                return True
        return False

    def place_behind(self, front: ObstacleSpec, anchor: Pose2D, labelled: bool) -> bool:
        """Place a solid beyond ``front`` as seen from ``anchor``, partly hidden by it."""
        fx, fy = front.position_m
        front_distance = math.hypot(fx - anchor.x_m, fy - anchor.y_m)
        for _ in range(_MAX_TRIES):
            solid = self._solid(labelled, fx, fy)
            depth = _bounding_radius_m(front) + _bounding_radius_m(solid) + self._config.gap_m
            distance = front_distance + depth + float(self._rng.uniform(0.0, 1.0))
            if distance > self._config.distance_m[1]:
                continue
            low, high = _bearing_span_rad(front, anchor)
            reach = math.asin(min(1.0, _bounding_radius_m(solid) / distance))
            bearing = anchor.theta_rad + float(self._rng.uniform(low - reach, high + reach))
            x = anchor.x_m + distance * math.cos(bearing)
            y = anchor.y_m + distance * math.sin(bearing)
            solid = solid.model_copy(update={"position_m": (round(x, 3), round(y, 3))})
            if self._fits(solid) and _partly_hides(front, solid, anchor):
                self.placed.append(solid)
                return True
        return False


def _room(config: SceneConfig) -> _Room:
    half_x, half_y = config.room_size_m[0] / 2.0, config.room_size_m[1] / 2.0
    return _Room(-half_x, half_x, -half_y, half_y)


def _draw_pose(rng: np.random.Generator, room: _Room, margin_m: float) -> Pose2D:
    x = round(float(rng.uniform(room.x_min + margin_m, room.x_max - margin_m)), 3)
    y = round(float(rng.uniform(room.y_min + margin_m, room.y_max - margin_m)), 3)
    theta_deg = round(float(rng.uniform(-180.0, 180.0)), 2)
    return Pose2D(x, y, math.radians(theta_deg))


def _static_poses(
    rng: np.random.Generator, config: SceneConfig, room: _Room, count: int
) -> tuple[Pose2D, ...] | None:
    poses: list[Pose2D] = []
    for _ in range(_MAX_TRIES):
        pose = _draw_pose(rng, room, config.pose_margin_m)
        if all(
            math.hypot(pose.x_m - p.x_m, pose.y_m - p.y_m) >= config.pose_spacing_m for p in poses
        ):
            poses.append(pose)
            if len(poses) == count:
                return tuple(poses)
    return None


def _drive(
    rng: np.random.Generator, config: SceneConfig, room: _Room
) -> tuple[Pose2D, tuple[DriveSegment, ...], tuple[Pose2D, ...]] | None:
    """A start pose, drive segments and the sampled path that stays in the room."""
    margin = RobotSpec().radius_m + config.clearance_m
    for _ in range(_MAX_TRIES):
        start = _draw_pose(rng, room, config.pose_margin_m)
        count = int(rng.integers(config.drive_segments[0], config.drive_segments[1] + 1))
        total = float(rng.uniform(*config.drive_duration_s))
        weights = rng.uniform(1.0, 2.0, count)
        drive = tuple(
            DriveSegment(
                float(rng.uniform(*config.drive_speed_mps)),
                float(rng.uniform(-config.max_turn_rate_radps, config.max_turn_rate_radps)),
                total * float(weight) / float(weights.sum()),
            )
            for weight in weights
        )
        path = drive_path(start, drive, config.path_step_s)
        if all(
            room.x_min + margin <= p.x_m <= room.x_max - margin
            and room.y_min + margin <= p.y_m <= room.y_max - margin
            for p in path
        ):
            return start, drive, path
    return None


#: A walker's height, metres (a person's).
_WALKER_HEIGHT_M = 1.7
#: How far ahead of the robot's first pose a walker's line starts, metres, and how long the
#: line is, metres.
_WALKER_DISTANCE_M = (1.5, 4.0)
_WALKER_LINE_M = (2.0, 4.0)
#: Lines drawn for a walker before a scene goes without it.
_WALKER_TRIES = 400


def _robot_timeline(
    mode: SceneMode, poses: Sequence[Pose2D], keep_clear: Sequence[Pose2D], config: SceneConfig
) -> tuple[float, Callable[[float], Pose2D]]:
    """How long the scene's frames last (seconds) and where the robot is at each time."""
    if mode == "drive":
        step = config.path_step_s

        def driving(t_s: float) -> Pose2D:
            return keep_clear[min(int(t_s / step), len(keep_clear) - 1)]

        return step * len(keep_clear), driving
    dwell = config.frames_per_pose / CameraSpec().rate_hz

    def posing(t_s: float) -> Pose2D:
        return poses[min(int(t_s / dwell), len(poses) - 1)]

    return dwell * len(poses), posing


def _segment_distance_m(a: FloatArray, b: FloatArray, point: FloatArray) -> float:
    ab = b - a
    length2 = float(ab @ ab)
    t = 0.0 if length2 == 0.0 else float(np.clip((point - a) @ ab / length2, 0.0, 1.0))
    return float(np.hypot(*(a + t * ab - point)))


def _walker(
    rng: np.random.Generator,
    config: SceneConfig,
    room: _Room,
    solids: Sequence[ObstacleSpec],
    anchors: Sequence[Pose2D],
    timeline: tuple[float, Callable[[float], Pose2D]],
) -> ObstacleSpec | None:
    """A walker in front of one of ``anchors`` (the robot's poses) that stays clear of the
    room's walls, the solids, the other walkers and the robot at every moment of the scene,
    or ``None`` when no draw does."""
    duration, robot_at = timeline
    robot_radius = RobotSpec().radius_m
    times = np.arange(0.0, duration + config.path_step_s, config.path_step_s)
    for _ in range(_WALKER_TRIES):
        anchor = anchors[int(rng.integers(len(anchors)))]
        radius = round(float(rng.uniform(*config.walker_radius_m)), 3)
        distance = float(rng.uniform(*_WALKER_DISTANCE_M))
        bearing = anchor.theta_rad + float(rng.uniform(-0.7, 0.7))
        start = np.round([anchor.x_m + distance * math.cos(bearing),
                          anchor.y_m + distance * math.sin(bearing)], 3)  # fmt: skip
        heading = float(rng.uniform(-math.pi, math.pi))
        length = float(rng.uniform(*_WALKER_LINE_M))
        end = np.round(start + length * np.array([math.cos(heading), math.sin(heading)]), 3)
        speed = round(float(rng.uniform(*config.walker_speed_mps)), 3)
        walker = ObstacleSpec(
            name="walker",
            position_m=(float(start[0]), float(start[1])),
            geometry=CylinderShape(shape="cylinder", radius_m=radius, height_m=_WALKER_HEIGHT_M),
            color=(0.35, 0.3, 0.55),
            path=PathSpec(waypoints_m=((float(end[0]), float(end[1])),), speed_mps=speed),
        )
        margin = radius + config.gap_m
        if not all(
            room.x_min + margin <= p[0] <= room.x_max - margin
            and room.y_min + margin <= p[1] <= room.y_max - margin
            for p in (start, end)
        ):
            continue
        if any(
            _segment_distance_m(start, end, np.asarray(s.position_m))
            < radius + _bounding_radius_m(s) + config.gap_m
            for s in solids
            if s.path is None
        ):
            continue
        clear = True
        for t in times:
            x, y = walker.position_at(float(t))
            robot = robot_at(float(t))
            if (
                math.hypot(x - robot.x_m, y - robot.y_m)
                < robot_radius + radius + config.clearance_m
            ):
                clear = False
                break
            for other in solids:
                if other.path is None:
                    continue
                ox, oy = other.position_at(float(t))
                if math.hypot(x - ox, y - oy) < radius + _bounding_radius_m(other) + config.gap_m:
                    clear = False
                    break
            if not clear:
                break
        if clear:
            return walker
    return None


def _layout(
    rng: np.random.Generator,
    mode: SceneMode,
    catalogue: Sequence[CataloguePhoto],
    config: SceneConfig,
) -> _Layout | None:
    """One draw of a scene's poses, drive and solids, or ``None`` when it breaks a rule."""
    room = _room(config)
    count = int(rng.integers(config.solids[0], config.solids[1] + 1))
    distractors = min(int(rng.binomial(count, config.distractor_share)), count - 1)
    drive: tuple[DriveSegment, ...] = ()
    if mode == "static":
        n_poses = int(rng.integers(config.static_poses[0], config.static_poses[1] + 1))
        drawn = _static_poses(rng, config, room, min(n_poses, count))
        if drawn is None:
            return None
        poses = keep_clear = drawn
    else:
        drawn_drive = _drive(rng, config, room)
        if drawn_drive is None:
            return None
        start, drive, keep_clear = drawn_drive
        poses = (start,)
    # Photo boxes come first, so the solids the poses face are photo boxes where possible.
    labelled = [True] * (count - distractors) + [False] * distractors
    facing, rest = labelled[: len(poses)], labelled[len(poses) :]
    rest = [bool(v) for v in rng.permutation(rest)]
    placer = _Placer(rng, config, room, keep_clear, catalogue)
    facing_rad = math.radians(config.facing_tolerance_deg)
    for pose, is_labelled in zip(poses, facing, strict=True):
        if not placer.place_around(pose, facing_rad, is_labelled):
            return None
    if rest and rng.random() < config.occlusion_share:
        placer.place_behind(placer.placed[0], poses[0], rest.pop())
    max_bearing = math.radians(config.max_bearing_deg)
    for is_labelled in rest:
        anchor = keep_clear[int(rng.integers(len(keep_clear)))]
        placer.place_around(anchor, max_bearing, is_labelled)
    solids = placer.placed
    half_fov = horizontal_fov_rad(CameraSpec()) / 2.0
    if len(solids) < config.solids[0] or not any(
        _out_of_view(solid, pose, half_fov) for solid in solids for pose in poses
    ):
        return None
    walkers: list[ObstacleSpec] = []
    if config.walkers[1] > 0:
        timeline = _robot_timeline(mode, poses, keep_clear, config)
        for _ in range(int(rng.integers(config.walkers[0], config.walkers[1] + 1))):
            walker = _walker(rng, config, room, [*solids, *walkers], keep_clear, timeline)
            if walker is not None:
                walkers.append(walker)
    return _Layout(
        poses=poses,
        drive=drive,
        obstacles=(*(s for s in solids if not isinstance(s, ObjectSpec)), *walkers),
        objects=tuple(s for s in solids if isinstance(s, ObjectSpec)),
    )


def _pose_data(pose: Pose2D) -> dict[str, float]:
    return {"x_m": pose.x_m, "y_m": pose.y_m, "theta_deg": round(math.degrees(pose.theta_rad), 2)}


def generate_scene(
    index: int,
    seed: int,
    catalogue: Sequence[CataloguePhoto],
    config: SceneConfig = _DEFAULT_CONFIG,
) -> EvalScene:
    """Scene ``index`` of ``seed``: the same for the same arguments, whatever else is generated.

    The scenario is named ``scene_{index:03d}``, its laser-noise seed is drawn from
    ``(seed, index)``, its robot starts at ``poses[0]`` and its mission's goal is that pose.
    Raises:
        ScenarioError: a negative index or seed, an empty catalogue, or a ``config`` no
            layout satisfies within the generator's tries.
    """
    if index < 0 or seed < 0:
        msg = f"index and seed must be non-negative, got index={index}, seed={seed}"
        raise ScenarioError(msg)
    if not catalogue:
        msg = "the photo catalogue is empty"
        raise ScenarioError(msg)
    rng = np.random.default_rng([seed, index])
    mode: SceneMode = "static" if (seed + index) % 2 == 0 else "drive"
    lighting_name = config.lightings[int(rng.integers(len(config.lightings)))]
    scenario_seed = int(rng.integers(2**31 - 1))
    for _ in range(_MAX_LAYOUTS):
        layout = _layout(rng, mode, catalogue, config)
        if layout is not None:
            break
    else:
        msg = (
            f"no {mode} layout of scene {index}, seed {seed} met the rules in {_MAX_LAYOUTS} "
            f"draws; loosen the SceneConfig ({config})"
        )
        raise ScenarioError(msg)
    room = _room(config)
    start = layout.poses[0]
    name = f"scene_{index:03d}"
    data: dict[str, Any] = {
        "name": name,
        "description": (
            f"Generated scene {index} of seed {seed}: {mode}, {len(layout.objects)} photo boxes, "
            f"{len(layout.obstacles)} distractors, {lighting_name} lighting."
        ),
        "seed": scenario_seed,
        "room": {
            "x_min_m": room.x_min,
            "x_max_m": room.x_max,
            "y_min_m": room.y_min,
            "y_max_m": room.y_max,
        },
        "obstacles": [s.model_dump(mode="json") for s in layout.obstacles],
        "objects": [s.model_dump(mode="json") for s in layout.objects],
        "robot": {"start": _pose_data(start)},
        "lighting": LIGHTINGS[lighting_name].model_dump(mode="json"),
        "mission": {"goal": _pose_data(start)},
    }
    scenario = parse_scenario(data, source=name)
    return EvalScene(
        scenario=scenario,
        mode=mode,
        poses=layout.poses,
        drive=layout.drive,
        lighting_name=lighting_name,
        frames_per_pose=config.frames_per_pose,
    )


def generate_scenes(
    n: int,
    seed: int,
    catalogue: Sequence[CataloguePhoto],
    config: SceneConfig = _DEFAULT_CONFIG,
) -> tuple[EvalScene, ...]:
    """Scenes ``0 … n − 1`` of ``seed`` (scene ``i`` equals ``generate_scene(i, seed, …)``).

    Raises:
        ScenarioError: ``n`` is negative, or as :func:`generate_scene`.
    """
    if n < 0:
        msg = f"the number of scenes must be non-negative, got {n}"
        raise ScenarioError(msg)
    return tuple(generate_scene(i, seed, catalogue, config) for i in range(n))
