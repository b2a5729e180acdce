"""Build a MuJoCo MJCF world (XML text plus in-memory texture assets) from a scenario.

No MuJoCo import here: the XML is plain text, so the world can be inspected and tested
without a renderer. Frames: the world frame of :mod:`lcfusion.adapters.sim.scenario`; the
robot body's origin lies on the floor under the robot centre, X forward, Y left, Z up; the
laser frame is the robot frame shifted to the laser's mount point.

The robot's geoms (chassis, wheels, laser housing) sit on the body named :data:`ROBOT_BODY`;
the laser's rays exclude that body, and only :data:`ROBOT_COLLIDER` takes part in collision
detection against the room (floor contacts are disabled through contype/conaffinity bits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import cv2
import numpy as np

from lcfusion.adapters.sim.scenario import (
    BoxShape,
    CameraSpec,
    ObstacleSpec,
    Scenario,
    TextureSpec,
    resolve_texture_path,
)
from lcfusion.core.types import Extrinsic, FloatArray, Transform3D, UInt8Image
from lcfusion.errors import ScenarioError

__all__ = [
    "CAMERA_NAME",
    "LASER_SITE",
    "MOVER_PREFIX",
    "ROBOT_BODY",
    "ROBOT_COLLIDER",
    "MjcfWorld",
    "build_world",
    "camera_axes_in_laser",
    "laser_to_camera_extrinsic",
    "load_texture_image",
]

ROBOT_BODY = "robot"
ROBOT_COLLIDER = "robot_collider"
CAMERA_NAME = "front_camera"
LASER_SITE = "laser"
#: A moving solid's mocap body is named this prefix and the solid's geom name.
MOVER_PREFIX = "mover_"

#: Side of the square face images a cube texture is built from, pixels.
_FACE_PX = 512

# MuJoCo lays a cube texture's side faces (±X "right"/"left", ±Y "up"/"down") out so that the
# photo looks upright only when each face image is pre-rotated by these quarter turns
# (np.rot90); measured by rendering each face head-on and matching it against the eight
# flips/rotations of the source image. The ±Z faces ("front"/"back": top and bottom) stay
# plain, like a carton printed on its sides.
_SIDE_QUARTER_TURNS = {"right": 1, "left": 3, "up": 2, "down": 0}
_PLAIN_FACES = ("front", "back")


@dataclass(frozen=True)
class MjcfWorld:
    """An MJCF document and the PNG assets it references (filename → bytes)."""

    xml: str
    assets: dict[str, bytes]


def load_texture_image(scenario: Scenario, texture: TextureSpec) -> UInt8Image:
    """The RGB photo (uint8, H×W×3) a texture names."""
    if texture.skimage is not None:
        from skimage import data

        # The bundled PNG read by OpenCV (the same pixels as skimage's reader, checked for
        # each PNG photo) spares importing skimage.io, ≈ 0.35 s of a run's start-up.
        png = Path(data.data_dir) / f"{texture.skimage}.png"
        bgr = cv2.imread(str(png), cv2.IMREAD_COLOR) if png.is_file() else None
        if bgr is not None:
            image = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        else:
            image = np.asarray(getattr(data, texture.skimage)(), dtype=np.uint8)
    else:
        path = resolve_texture_path(scenario, texture)
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            msg = f"texture file {path} is not a readable image"
            raise ScenarioError(msg)
        image = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    if image.ndim == 2:
        image = np.stack([image] * 3, axis=-1)
    rgb: UInt8Image = np.ascontiguousarray(image[..., :3])
    return rgb


def _png(image: UInt8Image) -> bytes:
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
    if not ok:
        msg = f"could not encode a {image.shape} texture as PNG"
        raise ScenarioError(msg)
    return bytes(encoded.tobytes())


def _vec(values: tuple[float, ...] | list[float] | FloatArray) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def camera_axes_in_laser(camera: CameraSpec) -> FloatArray:
    """Rows: the optical frame's X (right), Y (down), Z (forward) axes in the laser frame."""
    pitch = math.radians(camera.pitch_down_deg)
    z_axis = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    x_axis = np.array([0.0, -1.0, 0.0])
    y_axis = np.cross(z_axis, x_axis)
    return np.stack([x_axis, y_axis, z_axis])


def laser_to_camera_extrinsic(camera: CameraSpec) -> Extrinsic:
    """The true laser→camera-optical extrinsic of the simulated robot: X_cam = R·X_laser + t."""
    rotation = camera_axes_in_laser(camera)
    offset = np.asarray(camera.offset_from_laser_m, dtype=np.float64)
    transform = Transform3D(rotation, -rotation @ offset, "laser", "camera_optical")
    return Extrinsic(transform)


def _solid_geom(solid: ObstacleSpec, name: str, material: str | None) -> str:
    height = solid.height_m
    x, y = solid.position_m
    if isinstance(solid.geometry, BoxShape):
        sx, sy, sz = solid.geometry.size_m
        shape = f'type="box" size="{_vec((sx / 2, sy / 2, sz / 2))}"'
    else:
        shape = f'type="cylinder" size="{solid.geometry.radius_m:.6g} {height / 2:.6g}"'
    look = f'material="{material}"' if material else f'rgba="{_vec((*solid.color, 1.0))}"'
    if solid.path is not None:
        # A moving solid: its geom on a mocap body the simulator moves along the path.
        return (
            f'<body name={quoteattr(MOVER_PREFIX + name)} mocap="true" pos="{_vec((x, y, 0.0))}">'
            f'<geom name={quoteattr(name)} {shape} pos="{_vec((0.0, 0.0, height / 2))}" '
            f'euler="0 0 {solid.yaw_deg:.6g}" {look} contype="1" conaffinity="1"/></body>'
        )
    return (
        f'<geom name={quoteattr(name)} {shape} pos="{_vec((x, y, height / 2))}" '
        f'euler="0 0 {solid.yaw_deg:.6g}" {look} contype="1" conaffinity="1"/>'
    )


def _texture_assets(
    scenario: Scenario,
    key: str,
    solid: ObstacleSpec,
    texture: TextureSpec,
    assets: dict[str, bytes],
) -> str:
    photo = load_texture_image(scenario, texture)
    square = np.asarray(
        cv2.resize(photo, (_FACE_PX, _FACE_PX), interpolation=cv2.INTER_AREA), dtype=np.uint8
    )
    plain = np.empty_like(square)
    plain[:] = np.round(np.asarray(solid.color) * 255.0).astype(np.uint8)
    faces: dict[str, UInt8Image] = {
        face: np.ascontiguousarray(np.rot90(square, turns))
        for face, turns in _SIDE_QUARTER_TURNS.items()
    }
    faces.update(dict.fromkeys(_PLAIN_FACES, plain))
    files = []
    for face, image in faces.items():
        filename = f"{key}_{face}.png"
        assets[filename] = _png(image)
        files.append(f'file{face}="{filename}"')
    return (
        f'<texture name="{key}" type="cube" {" ".join(files)}/>'
        f'<material name="{key}" texture="{key}" specular="0.05" shininess="0.1"/>'
    )


def _walls(scenario: Scenario) -> list[str]:
    room = scenario.room
    t, h = room.wall_thickness_m, room.wall_height_m
    cx = (room.x_min_m + room.x_max_m) / 2
    cy = (room.y_min_m + room.y_max_m) / 2
    half_x = (room.x_max_m - room.x_min_m) / 2 + t
    half_y = (room.y_max_m - room.y_min_m) / 2 + t
    walls = {
        "wall_south": ((cx, room.y_min_m - t / 2, h / 2), (half_x, t / 2, h / 2)),
        "wall_north": ((cx, room.y_max_m + t / 2, h / 2), (half_x, t / 2, h / 2)),
        "wall_west": ((room.x_min_m - t / 2, cy, h / 2), (t / 2, half_y, h / 2)),
        "wall_east": ((room.x_max_m + t / 2, cy, h / 2), (t / 2, half_y, h / 2)),
    }
    return [
        f'<geom name="{name}" type="box" pos="{_vec(pos)}" size="{_vec(size)}" '
        f'material="wall" contype="1" conaffinity="1"/>'
        for name, (pos, size) in walls.items()
    ]


def _robot(scenario: Scenario) -> str:
    robot, laser, camera = scenario.robot, scenario.laser, scenario.camera
    start = robot.start
    clearance = 0.06
    chassis_half = (robot.length_m / 2, robot.width_m / 2, (robot.height_m - clearance) / 2)
    wheel_y = robot.wheel_separation_m / 2
    cam_pos = np.array([laser.x_m, 0.0, laser.height_m]) + np.asarray(camera.offset_from_laser_m)
    axes = camera_axes_in_laser(camera)
    # A MuJoCo camera looks along its −Z with +Y up: its X is the optical X, its Y is −optical Y.
    xyaxes = _vec((*axes[0], *(-axes[1])))
    mast_top = cam_pos[2]
    return f"""
<body name="{ROBOT_BODY}" pos="{_vec((start.x_m, start.y_m, 0.0))}"
      euler="0 0 {start.theta_deg:.6g}">
  <freejoint name="robot_pose"/>
  <geom name="{ROBOT_COLLIDER}" type="cylinder" size="{robot.radius_m:.6g} {robot.height_m / 2:.6g}"
        pos="0 0 {robot.height_m / 2 + 0.005:.6g}" rgba="0 0 0 0" contype="1" conaffinity="1"/>
  <geom name="chassis" type="box" size="{_vec(chassis_half)}"
        pos="0 0 {clearance + chassis_half[2]:.6g}" rgba="0.75 0.1 0.1 1" contype="0"
        conaffinity="0"/>
  <geom name="wheel_left" type="cylinder" size="{robot.wheel_radius_m:.6g} 0.025"
        pos="0 {wheel_y:.6g} {robot.wheel_radius_m:.6g}" euler="90 0 0" rgba="0.1 0.1 0.1 1"
        contype="0" conaffinity="0"/>
  <geom name="wheel_right" type="cylinder" size="{robot.wheel_radius_m:.6g} 0.025"
        pos="0 {-wheel_y:.6g} {robot.wheel_radius_m:.6g}" euler="90 0 0" rgba="0.1 0.1 0.1 1"
        contype="0" conaffinity="0"/>
  <geom name="laser_housing" type="box" size="0.07 0.07 0.05"
        pos="{laser.x_m:.6g} 0 {laser.height_m - 0.06:.6g}" rgba="0.2 0.3 0.8 1" contype="0"
        conaffinity="0"/>
  <geom name="mast" type="cylinder" size="0.015 {(mast_top - laser.height_m) / 2:.6g}"
        pos="{cam_pos[0] - 0.05:.6g} {cam_pos[1]:.6g} {(mast_top + laser.height_m) / 2:.6g}"
        rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
  <site name="{LASER_SITE}" pos="{laser.x_m:.6g} 0 {laser.height_m:.6g}" size="0.01"/>
  <camera name="{CAMERA_NAME}" pos="{_vec(cam_pos)}" xyaxes="{xyaxes}"
          fovy="{camera.fovy_deg:.6g}"/>
</body>"""


def build_world(scenario: Scenario) -> MjcfWorld:
    """The MJCF world of ``scenario``: floor, walls, obstacles, objects, robot, laser, camera.

    Shadows are off (they cost most of the software-rendering time and the laser does not
    see them); a headlight plus one directional ceiling light, set by ``scenario.lighting``,
    give even illumination.
    """
    room = scenario.room
    assets: dict[str, bytes] = {}
    materials: list[str] = [
        f'<material name="wall" rgba="{_vec((*room.wall_color, 1.0))}" specular="0"/>',
        f'<material name="floor" rgba="{_vec((*room.floor_color, 1.0))}" specular="0"/>',
    ]
    geoms: list[str] = []
    groups = (("obstacle", scenario.obstacles), ("object", scenario.objects))
    for group, solids in groups:
        for index, solid in enumerate(solids):
            key = f"{group}_{index}"
            material = None
            if solid.texture is not None:
                materials.append(_texture_assets(scenario, key, solid, solid.texture, assets))
                material = key
            geoms.append(_solid_geom(solid, key, material))
    cx = (room.x_min_m + room.x_max_m) / 2
    cy = (room.y_min_m + room.y_max_m) / 2
    floor_half = ((room.x_max_m - room.x_min_m) / 2 + 1, (room.y_max_m - room.y_min_m) / 2 + 1)
    off_w = max(scenario.camera.width_px, 640)
    off_h = max(scenario.camera.height_px, 480)
    light_z = room.wall_height_m + 2.0
    light = scenario.lighting
    headlight_ambient = _vec((light.headlight_ambient,) * 3)
    headlight_diffuse = _vec((light.headlight_diffuse,) * 3)
    ceiling_diffuse = _vec((light.ceiling_diffuse,) * 3)
    ceiling_dir = _vec(light.ceiling_direction)
    xml = f"""<mujoco model={quoteattr(scenario.name)}>
<compiler angle="degree"/>
<option gravity="0 0 0"/>
<visual>
  <quality shadowsize="0" offsamples="{scenario.camera.antialias_samples}"/>
  <global offwidth="{off_w}" offheight="{off_h}"/>
  <headlight ambient="{headlight_ambient}" diffuse="{headlight_diffuse}" specular="0 0 0"/>
  <map znear="0.01"/>
</visual>
<asset>
  {"".join(materials)}
</asset>
<worldbody>
  <light name="ceiling" pos="{_vec((cx, cy, light_z))}" dir="{ceiling_dir}" directional="true"
         castshadow="false" diffuse="{ceiling_diffuse}"/>
  <geom name="floor" type="plane" size="{_vec((*floor_half, 0.1))}" pos="{_vec((cx, cy, 0))}"
        material="floor" contype="2" conaffinity="2"/>
  {"".join(_walls(scenario))}
  {"".join(geoms)}
  {_robot(scenario)}
</worldbody>
</mujoco>
"""
    return MjcfWorld(xml=xml, assets=assets)
