"""Conversions between rospy messages and lcfusion's core types (real message classes)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from lcfusion.adapters import ros1
from lcfusion.adapters.formats.extrinsic import save_extrinsic
from lcfusion.adapters.ros1 import INSTALL_HINT, RosSettings, RosTopics
from lcfusion.core.types import CameraModel, Extrinsic, LaserScan, Pose2D, Transform3D, Twist
from lcfusion.errors import CameraModelError, ImageError

if not ros1.ros_available():
    pytest.skip(f"ROS 1 is not installed: {INSTALL_HINT}", allow_module_level=True)

import_module = __import__("importlib").import_module
sensor_msgs = import_module("sensor_msgs.msg")
std_msgs = import_module("std_msgs.msg")


def _rgb(height: int = 4, width: int = 5) -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)


def _raw_image(pixels: np.ndarray, encoding: str, pad: int = 0) -> Any:
    height, width = pixels.shape[:2]
    rows = pixels.reshape(height, -1)
    step = rows.shape[1] + pad
    data = np.zeros((height, step), dtype=np.uint8)
    data[:, : rows.shape[1]] = rows
    return sensor_msgs.Image(
        height=height, width=width, encoding=encoding, step=step, data=data.tobytes()
    )


def test_scan_round_trips_through_a_laserscan_message() -> None:
    scan = LaserScan(
        12.25, "laser", -0.5, 0.01, 0.1, 10.0, np.array([1.0, np.inf, 2.5]), np.array([1, 2, 3])
    )
    back = ros1.scan_from_msg(ros1.scan_to_msg(scan))
    assert back.stamp_s == pytest.approx(12.25, abs=1e-9)
    assert back.frame_id == "laser"
    assert back.angle_min_rad == pytest.approx(-0.5)
    assert back.angle_increment_rad == pytest.approx(0.01)
    np.testing.assert_allclose(back.ranges_m, scan.ranges_m, rtol=1e-6)
    assert back.intensities is not None
    np.testing.assert_allclose(back.intensities, [1, 2, 3])


@pytest.mark.parametrize(
    ("encoding", "convert"),
    [
        ("rgb8", lambda rgb: rgb),
        ("bgr8", lambda rgb: rgb[:, :, ::-1]),
        ("rgba8", lambda rgb: np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])),
        ("bgra8", lambda rgb: np.dstack([rgb[:, :, ::-1], np.zeros(rgb.shape[:2], np.uint8)])),
    ],
)
def test_colour_encodings_decode_to_the_same_rgb_pixels(encoding: str, convert: Any) -> None:
    rgb = _rgb()
    msg = _raw_image(np.ascontiguousarray(convert(rgb)), encoding, pad=3)
    np.testing.assert_array_equal(ros1.image_from_msg(msg), rgb)


def test_mono8_decodes_to_three_equal_channels() -> None:
    grey = np.arange(20, dtype=np.uint8).reshape(4, 5, 1)
    rgb = ros1.image_from_msg(_raw_image(grey, "mono8"))
    assert rgb.shape == (4, 5, 3)
    np.testing.assert_array_equal(rgb[:, :, 1], grey[:, :, 0])


def test_bayer_rggb_decodes_a_uniform_colour() -> None:
    mosaic = np.zeros((8, 8), dtype=np.uint8)
    mosaic[0::2, 0::2] = 200  # R
    mosaic[0::2, 1::2] = 100  # G
    mosaic[1::2, 0::2] = 100  # G
    mosaic[1::2, 1::2] = 50  # B
    rgb = ros1.image_from_msg(_raw_image(mosaic[:, :, None], "bayer_rggb8"))
    np.testing.assert_array_equal(rgb[3, 3], [200, 100, 50])


def test_depth_images_are_rejected_with_the_encoding_named() -> None:
    msg = sensor_msgs.Image(height=2, width=2, encoding="16UC1", step=4, data=bytes(8))
    with pytest.raises(ImageError, match="unsupported image encoding '16UC1'"):
        ros1.image_from_msg(msg)


def test_a_short_image_buffer_is_rejected() -> None:
    msg = sensor_msgs.Image(height=4, width=5, encoding="rgb8", step=15, data=bytes(30))
    with pytest.raises(ImageError, match="needs 60 bytes"):
        ros1.image_from_msg(msg)


def test_rgb_image_round_trips_through_an_image_message() -> None:
    rgb = _rgb(6, 7)
    msg = ros1.image_to_msg(rgb, 3.5, "camera")
    assert msg.encoding == "rgb8"
    assert ros1.stamp_of(msg) == pytest.approx(3.5)
    np.testing.assert_array_equal(ros1.image_from_msg(msg), rgb)


def test_png_compressed_image_decodes_losslessly_to_rgb() -> None:
    rgb = _rgb(6, 7)
    ok, png = cv2.imencode(".png", rgb[:, :, ::-1])
    assert ok
    msg = sensor_msgs.CompressedImage(format="png", data=png.tobytes())
    np.testing.assert_array_equal(ros1.compressed_image_from_msg(msg), rgb)


def test_corrupt_compressed_image_is_an_image_error() -> None:
    msg = sensor_msgs.CompressedImage(format="jpeg", data=b"\xff\xd8 not a jpeg")
    with pytest.raises(ImageError, match=r"cannot decode compressed image \(format 'jpeg'"):
        ros1.compressed_image_from_msg(msg)


def test_camera_model_round_trips_through_camera_info() -> None:
    camera = CameraModel.from_intrinsics(
        500.0,
        510.0,
        320.5,
        240.5,
        640,
        480,
        distortion=(0.1, -0.2, 0.001, 0.002, 0.05),
        frame_id="cam_optical",
    )
    back = ros1.camera_from_msg(ros1.camera_to_msg(camera, 1.0))
    np.testing.assert_allclose(back.K, camera.K)
    np.testing.assert_allclose(back.distortion, camera.distortion)
    assert (back.width_px, back.height_px, back.frame_id) == (640, 480, "cam_optical")


def test_unknown_distortion_model_is_a_camera_model_error() -> None:
    msg = ros1.camera_to_msg(CameraModel.from_intrinsics(1, 1, 0, 0, 2, 2), 0.0)
    msg.distortion_model = "fisheye_magic"
    with pytest.raises(CameraModelError, match="'fisheye_magic'"):
        ros1.camera_from_msg(msg)


def test_odometry_round_trips_pose_and_twist() -> None:
    pose, twist = ros1.odometry_from_msg(
        ros1.odometry_to_msg(Pose2D(1.0, -2.0, 2.5), Twist(0.3, -0.4), 7.0)
    )
    assert (pose.x_m, pose.y_m) == pytest.approx((1.0, -2.0))
    assert pose.theta_rad == pytest.approx(2.5)
    assert (twist.linear_mps, twist.angular_radps) == pytest.approx((0.3, -0.4))


def test_twist_message_carries_linear_x_and_angular_z_only() -> None:
    msg = ros1.twist_to_msg(Twist(0.25, -0.5))
    assert (msg.linear.x, msg.linear.y, msg.angular.z, msg.angular.x) == (0.25, 0.0, -0.5, 0.0)


def test_markers_place_each_detection_at_its_distance_and_bearing() -> None:
    record = {
        "stamp": 4.0,
        "detections": [
            {"label": "espresso", "score": 2.7, "distance_m": 2.0, "bearing_rad": math.pi / 2}
        ],
    }
    markers = ros1.detections_to_markers(json.loads(json.dumps(record)), "laser").markers
    assert markers[0].action == markers[0].DELETEALL
    cylinder, text = markers[1], markers[2]
    assert (cylinder.pose.position.x, cylinder.pose.position.y) == pytest.approx((0.0, 2.0))
    assert cylinder.header.frame_id == "laser"
    assert text.text == "espresso 2.70 2.00 m"


def test_settings_pick_compressed_transport_from_the_topic_name() -> None:
    assert RosSettings(topics=RosTopics(image="/camera/image_raw/compressed")).compressed()
    assert not RosSettings().compressed()
    assert RosSettings(image_transport="compressed").compressed()


def test_extrinsic_yaml_takes_precedence_over_tf(tmp_path: Path) -> None:
    extrinsic = Extrinsic(Transform3D.from_rpy(0.1, -0.2, 0.3, [0.05, 0.3, 0.01]))
    path = save_extrinsic(extrinsic, tmp_path / "extrinsic.yaml")
    loaded = ros1.resolve_extrinsic(RosSettings(extrinsic_yaml=str(path)), "laser", "camera")
    np.testing.assert_allclose(
        loaded.laser_to_camera.as_matrix(), extrinsic.laser_to_camera.as_matrix()
    )
