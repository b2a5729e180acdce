"""Synthetic but realistic ROS 1 and ROS 2 bags for the bag tests: laser, camera, TF, an object.

The scene: a laser at the origin (frame ``laser``), a wall 5 m ahead, and an object 0.4 m
wide at ``OBJECT_X_M`` straight ahead. The camera's optical frame sits 0.1 m above the laser,
looking along laser X. Images are a grey background with a real photo (from
``../shared/data/objects`` when present, else a drawn pattern) pasted where the object
projects, so crops at the detected boxes contain it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lcfusion.adapters.ros.messages import scan_to_msg
from lcfusion.adapters.rosbag import BagWriter
from lcfusion.adapters.rosbag.reader import SCAN_TYPE
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, Transform3D, UInt8Image

__all__ = [
    "CAMERA",
    "EXTRINSIC",
    "OBJECT_X_M",
    "SceneBag",
    "scene_image",
    "scene_scan",
    "write_messy_bag",
    "write_scene_bag",
]

OBJECT_X_M = 2.0
OBJECT_HALF_WIDTH_M = 0.2
CAMERA = CameraModel.from_intrinsics(
    500.0, 500.0, 160.0, 120.0, 320, 240, frame_id="camera_optical"
)
# Laser X forward, Y left, Z up → optical Z forward, X right, Y down; camera 0.1 m above.
_R = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
LASER_TO_CAMERA = Transform3D(_R, -_R @ np.array([0.0, 0.0, 0.1]), "laser", "camera_optical")
EXTRINSIC = Extrinsic(LASER_TO_CAMERA)
_PHOTO = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "objects"


def scene_scan(stamp_s: float, object_x_m: float = OBJECT_X_M) -> LaserScan:
    """A 181-beam scan over ±45° (0.5°): the wall at 5 m and the object at ``object_x_m``."""
    bearings = np.deg2rad(np.linspace(-45.0, 45.0, 181))
    ranges = 5.0 / np.cos(bearings)
    lateral = np.tan(bearings) * object_x_m
    on_object = np.abs(lateral) <= OBJECT_HALF_WIDTH_M
    ranges[on_object] = object_x_m / np.cos(bearings[on_object])
    return LaserScan(
        stamp_s, "laser", float(bearings[0]), float(np.deg2rad(0.5)), 0.05, 10.0, ranges
    )


def _photo() -> UInt8Image:
    files = sorted(_PHOTO.glob("*carton*.JPEG")) if _PHOTO.is_dir() else []
    if files:
        bgr = cv2.imread(str(files[0]), cv2.IMREAD_COLOR)
        if bgr is not None:
            return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    pattern = np.zeros((64, 64, 3), np.uint8)
    pattern[::8] = (200, 120, 40)
    pattern[:, ::8] = (40, 120, 200)
    return pattern


def scene_image(object_x_m: float = OBJECT_X_M) -> UInt8Image:
    """The camera's RGB view: the photo pasted over the object's projected extent."""
    image = np.full((CAMERA.height_px, CAMERA.width_px, 3), 128, np.uint8)
    half_px = int(CAMERA.fx * OBJECT_HALF_WIDTH_M / object_x_m)
    # The object spans 0.5 m above to 0.3 m below the scan plane; the camera is 0.1 m up.
    top = max(0, int(CAMERA.cy - CAMERA.fy * 0.4 / object_x_m))
    bottom = min(CAMERA.height_px, int(CAMERA.cy + CAMERA.fy * 0.4 / object_x_m))
    left, right = int(CAMERA.cx) - half_px, int(CAMERA.cx) + half_px
    image[top:bottom, left:right] = cv2.resize(_photo(), (right - left, bottom - top))
    return image


@dataclass(frozen=True)
class SceneBag:
    """A written scene bag and what is in it."""

    path: Path
    n_scans: int
    scan_stamps_s: tuple[float, ...]


def write_scene_bag(
    path: Path,
    n_scans: int = 10,
    t0_s: float = 1000.0,
    scan_period_s: float = 0.1,
    image_delay_s: float = 0.01,
    encoding: str = "rgb8",
    compressed: bool = False,
    with_tf: bool = True,
    image_size: tuple[int, int] | None = None,
    corrupt_image_at: int | None = None,
    bag_format: str = "ros1",
) -> SceneBag:
    """Write ``n_scans`` scans with one image each (``image_delay_s`` after), camera_info and a
    static TF. ``image_size`` (w, h) writes images of another size than camera_info;
    ``corrupt_image_at`` writes an unusable image for that scan (a corrupt JPEG when
    ``compressed``, else a 16UC1 depth image). ``bag_format`` is one of
    :data:`~lcfusion.adapters.rosbag.BAG_FORMATS` (a rosbag2 bag is a folder at ``path``)."""
    image = scene_image()
    if image_size is not None:
        image = np.asarray(cv2.resize(image, image_size), dtype=np.uint8)
    stamps = []
    with BagWriter(path, bag_format) as writer:
        if with_tf:
            writer.write_transforms([LASER_TO_CAMERA.inverse()], t0_s, static=True)
        for k in range(n_scans):
            t = t0_s + k * scan_period_s
            stamps.append(t)
            writer.write_camera_info(CAMERA, t)
            writer.write_scan(scene_scan(t))
            if compressed:
                if k == corrupt_image_at:
                    writer.write_compressed_image(b"\xff\xd8 not a jpeg", t + image_delay_s)
                else:
                    writer.write_compressed_image(image, t + image_delay_s)
            elif k == corrupt_image_at:
                writer.write_image(np.zeros((4, 4), np.uint16), t + image_delay_s, encoding="16UC1")
            else:
                pixels = (
                    np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.uint8)
                    if encoding == "mono8"
                    else image
                )
                writer.write_image(pixels, t + image_delay_s, encoding=encoding)
    return SceneBag(path, n_scans, tuple(stamps))


def write_messy_bag(path: Path) -> Path:
    """A 25 Hz laser and a 15 Hz JPEG camera that do not line up, recorded a little out of
    stamp order; camera_info once at the start (latched) and once later; two malformed
    scans (warnings while reading) and two corrupt images (warnings while processing)."""
    image = scene_image()
    with BagWriter(path) as writer:
        writer.write_transforms([EXTRINSIC.laser_to_camera.inverse()], 100.0, static=True)
        writer.write_camera_info(CAMERA, 100.0)
        for k in range(75):
            t = 100.0 + 0.04 * k
            log = t + (0.03 if k % 7 == 3 else 0.0)  # a late recording now and then
            scan = scene_scan(t, object_x_m=1.5 + 0.01 * k)
            if k in (11, 40):
                msg = scan_to_msg(scan, writer.message_types, k)
                broken = dataclasses.replace(msg, angle_max=msg.angle_max + 1.0)
                writer.write_message("/scan", SCAN_TYPE, broken, log)
            else:
                writer.write_scan(scan, log_time_s=log)
        for j in range(45):
            t = 100.013 + j / 15.0
            payload = b"\xff\xd8 broken" if j in (9, 30) else image
            writer.write_compressed_image(payload, t, log_time_s=t + 0.002)
        writer.write_camera_info(CAMERA, 101.5)
    return path
