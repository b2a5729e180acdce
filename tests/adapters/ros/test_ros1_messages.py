"""The one message layer, both ways, on both paths: live rospy messages and bag messages.

One table of messages, valid and invalid, each built once against
:class:`~lcfusion.adapters.ros.messages.MessageTypes` and run through

* the live path: rospy's message classes, serialised and deserialised by genpy as a
  subscriber receives them (skipped without ROS 1), and
* the bag path: written with :class:`BagWriter` (rosbags) and read back with
  :class:`BagReader`,

then converted by the same ``*_from_msg`` function. Each path must give the table's core
values or its error class and message, and the two paths must agree exactly.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore
from tests.fakes import detection_at

from lcfusion.adapters.ros import (
    INSTALL_HINT,
    MessageTypes,
    RospyTypes,
    StampedTransform,
    camera_from_msg,
    camera_to_msg,
    compressed_image_from_msg,
    compressed_image_to_msg,
    detections_to_markers,
    image_from_msg,
    image_to_msg,
    odometry_from_msg,
    odometry_to_msg,
    ros_available,
    scan_from_msg,
    scan_to_msg,
    tf_to_msg,
    transform_to_msg,
    transforms_from_msg,
    twist_to_msg,
)
from lcfusion.adapters.rosbag import BagReader, BagWriter, TypestoreTypes, ros1_typestore
from lcfusion.core.types import (
    CameraModel,
    DistortionModel,
    LaserScan,
    Pose2D,
    Transform3D,
    Twist,
)
from lcfusion.errors import CameraModelError, ImageError, RosError, ScanError, TransformError

STAMP_S = 12.25
RNG = np.random.default_rng(7)
RGB = RNG.integers(0, 256, size=(6, 8, 3), dtype=np.uint8)
#: A flat colour: demosaicing reproduces it exactly away from the border.
FLAT = np.full((10, 12, 3), (200, 100, 30), dtype=np.uint8)
CAMERA = CameraModel.from_intrinsics(
    500.0, 510.0, 4.0, 3.0, 8, 6, distortion=(0.1, -0.2, 0.001, 0.002, 0.05), frame_id="/cam"
)
BASE_TO_LASER = Transform3D.from_rpy(0.0, 0.0, 0.3, [0.2, 0.0, 0.3], "/laser", "base_link")
LASER_TO_CAMERA = Transform3D.from_rpy(-1.2, 0.1, -1.5, [0.05, 0.1, 0.0], "camera", "laser")


def _scan(frame_id: str = "laser", intensities: bool = True) -> LaserScan:
    ranges = np.linspace(0.5, 7.5, 11)
    return LaserScan(
        STAMP_S, frame_id, -0.5, 0.1, 0.1, 8.0, ranges, np.arange(11.0) if intensities else None
    )


# --- building the table's messages (each against either factory) ---------------------------


def _image(pixels: np.ndarray, encoding: str, /, **fields: Any) -> Callable[[MessageTypes], Any]:
    def build(types: MessageTypes) -> Any:
        msg = image_to_msg(pixels, STAMP_S, "/cam", types, encoding)
        for name, value in fields.items():
            setattr(msg, name, value)
        return msg

    return build


def _padded(pixels: np.ndarray, pad: int) -> Callable[[MessageTypes], Any]:
    def build(types: MessageTypes) -> Any:
        height = pixels.shape[0]
        rows = pixels.reshape(height, -1)
        padded = np.zeros((height, rows.shape[1] + pad), np.uint8)
        padded[:, : rows.shape[1]] = rows
        msg = image_to_msg(pixels, STAMP_S, "/cam", types)
        msg.step = padded.shape[1]
        msg.data = types.array(padded.reshape(-1), np.uint8)
        return msg

    return build


def _short_buffer(types: MessageTypes) -> Any:
    msg = image_to_msg(RGB, STAMP_S, "cam", types)
    msg.data = types.array(np.zeros(100, np.uint8), np.uint8)
    return msg


def _compressed(payload: np.ndarray | bytes, fmt: str) -> Callable[[MessageTypes], Any]:
    return lambda types: compressed_image_to_msg(payload, STAMP_S, "cam", types, fmt)


def _png_as(fmt: str) -> Callable[[MessageTypes], Any]:
    ok, png = cv2.imencode(".png", RGB[:, :, ::-1])
    assert ok
    return _compressed(png.tobytes(), fmt)


def _camera(camera: CameraModel, **fields: Any) -> Callable[[MessageTypes], Any]:
    def build(types: MessageTypes) -> Any:
        msg = camera_to_msg(camera, STAMP_S, types)
        for name, value in fields.items():
            setattr(msg, name, types.array(value, np.float64) if name in ("K", "D") else value)
        return msg

    return build


def _scan_msg(scan: LaserScan, **fields: Any) -> Callable[[MessageTypes], Any]:
    def build(types: MessageTypes) -> Any:
        msg = scan_to_msg(scan, types)
        for name, value in fields.items():
            setattr(msg, name, value)
        return msg

    return build


def _tf(*edges: Transform3D, rotation_w: float | None = None) -> Callable[[MessageTypes], Any]:
    def build(types: MessageTypes) -> Any:
        stamped = [transform_to_msg(edge, STAMP_S, types) for edge in edges]
        if rotation_w is not None:
            stamped[0].transform.rotation.w = rotation_w
        return tf_to_msg(stamped, types)

    return build


def _ros2_camera_info(types: MessageTypes) -> Any:
    """A ROS 2 ``sensor_msgs/CameraInfo`` (lower-case ``k``, ``d``; a header without seq)."""
    k = CAMERA.K.reshape(-1)
    return types.new(
        "sensor_msgs/CameraInfo",
        header=types.new("std_msgs/Header", stamp=types.time(12, 250_000_000), frame_id="/cam"),
        height=6,
        width=8,
        distortion_model="plumb_bob",
        d=types.array(CAMERA.distortion, np.float64),
        k=types.array(k, np.float64),
        r=types.array(np.eye(3).reshape(-1), np.float64),
        p=types.array(np.zeros(12), np.float64),
        binning_x=0,
        binning_y=0,
        roi=types.new(
            "sensor_msgs/RegionOfInterest",
            x_offset=0,
            y_offset=0,
            height=0,
            width=0,
            do_rectify=False,
        ),
    )


# --- what the table expects ---------------------------------------------------------------


def _rgb_equals(expected: np.ndarray, border: int = 0) -> Callable[[Any], None]:
    def check(rgb: Any) -> None:
        assert rgb.dtype == np.uint8
        assert rgb.shape == (*expected.shape[:2], 3)
        inner = slice(border, -border or None)
        np.testing.assert_array_equal(rgb[inner, inner], expected[inner, inner])

    return check


def _grey(values: np.ndarray) -> np.ndarray:
    return np.repeat(values[:, :, None], 3, axis=2)


def _close_to(expected: np.ndarray, mean_error: float) -> Callable[[Any], None]:
    def check(rgb: Any) -> None:
        assert rgb.shape == expected.shape
        assert np.abs(rgb.astype(int) - expected.astype(int)).mean() <= mean_error

    return check


def _scan_is(expected: LaserScan) -> Callable[[Any], None]:
    def check(scan: Any) -> None:
        assert scan.stamp_s == pytest.approx(STAMP_S, abs=1e-9)
        assert scan.frame_id == expected.frame_id.lstrip("/")
        assert scan.angle_min_rad == pytest.approx(expected.angle_min_rad, rel=1e-6)
        assert scan.angle_increment_rad == pytest.approx(expected.angle_increment_rad, rel=1e-6)
        np.testing.assert_allclose(scan.ranges_m, expected.ranges_m, rtol=1e-6)  # float32
        if expected.intensities is None:
            assert scan.intensities is None
        else:
            np.testing.assert_allclose(scan.intensities, expected.intensities)

    return check


def _camera_is(
    distortion: tuple[float, ...], model: DistortionModel = DistortionModel.PLUMB_BOB
) -> Callable[[Any], None]:
    def check(camera: Any) -> None:
        np.testing.assert_allclose(camera.K, CAMERA.K)
        np.testing.assert_allclose(camera.distortion, distortion)
        assert (camera.width_px, camera.height_px, camera.frame_id) == (8, 6, "cam")
        assert camera.distortion_model is model

    return check


def _edges_are(*expected: Transform3D) -> Callable[[Any], None]:
    def check(edges: Any) -> None:
        assert [(e.parent, e.child) for e in edges] == [
            (t.target.lstrip("/"), t.source.lstrip("/")) for t in expected
        ]
        for edge, transform in zip(edges, expected, strict=True):
            assert isinstance(edge, StampedTransform)
            assert edge.stamp_s == pytest.approx(STAMP_S, abs=1e-9)
            np.testing.assert_allclose(
                edge.child_to_parent.as_matrix(), transform.as_matrix(), atol=1e-12
            )

    return check


def _odometry_is(pose: Pose2D, twist: Twist) -> Callable[[Any], None]:
    def check(value: Any) -> None:
        got_pose, got_twist = value
        assert (got_pose.x_m, got_pose.y_m, got_pose.theta_rad) == pytest.approx(
            (pose.x_m, pose.y_m, pose.theta_rad)
        )
        assert got_twist == pytest.approx(twist)

    return check


@dataclass(frozen=True)
class Case:
    """One message of the table and what converting it must give (a check, or an error)."""

    id: str
    msgtype: str  # ROS 1 spelling
    build: Callable[[MessageTypes], Any]
    check: Callable[[Any], None] | None = None
    error: tuple[type[Exception], str] | None = None
    ros2: bool = False  # a ROS 2 definition: bags only (rospy messages are ROS 1)


IMAGE, COMPRESSED = "sensor_msgs/Image", "sensor_msgs/CompressedImage"
INFO, SCAN = "sensor_msgs/CameraInfo", "sensor_msgs/LaserScan"
TF, ODOM = "tf2_msgs/TFMessage", "nav_msgs/Odometry"
BGRA = np.dstack([RGB[:, :, ::-1], np.full(RGB.shape[:2], 9, np.uint8)])
RGBA = np.dstack([RGB, np.full(RGB.shape[:2], 255, np.uint8)])
MONO = RGB[:, :, 1].copy()

CASES = [
    Case("rgb8", IMAGE, _image(RGB, "rgb8"), _rgb_equals(RGB)),
    Case("upper-case RGB8", IMAGE, _image(RGB, "rgb8", encoding="RGB8"), _rgb_equals(RGB)),
    Case("bgr8", IMAGE, _image(RGB, "bgr8"), _rgb_equals(RGB)),
    Case("upper-case BGR8", IMAGE, _image(RGB, "bgr8", encoding="BGR8"), _rgb_equals(RGB)),
    Case("bgra8", IMAGE, _image(BGRA, "bgra8"), _rgb_equals(RGB)),
    Case("rgba8", IMAGE, _image(RGBA, "rgba8"), _rgb_equals(RGB)),
    Case("mono8", IMAGE, _image(MONO, "mono8"), _rgb_equals(_grey(MONO))),
    Case("8UC1 as mono8", IMAGE, _image(MONO, "8UC1"), _rgb_equals(_grey(MONO))),
    Case("8UC3 as bgr8", IMAGE, _image(RGB[:, :, ::-1], "8UC3"), _rgb_equals(RGB)),
    *(
        Case(enc, IMAGE, _image(FLAT, enc), _rgb_equals(FLAT, border=2))
        for enc in ("bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8")
    ),
    Case(
        "upper-case BAYER_RGGB8",
        IMAGE,
        _image(FLAT, "bayer_rggb8", encoding="BAYER_RGGB8"),
        _rgb_equals(FLAT, border=2),
    ),
    Case("padded rows", IMAGE, _padded(RGB, pad=5), _rgb_equals(RGB)),
    Case(
        "short buffer",
        IMAGE,
        _short_buffer,
        error=(ImageError, r"^rgb8 image 8x6 needs step >= 24 and 144 bytes, got step 24 and 100"),
    ),
    Case(
        "step below the width",
        IMAGE,
        _image(RGB, "rgb8", step=20),
        error=(ImageError, r"needs step >= 24 and 120 bytes, got step 20 and 144 bytes"),
    ),
    Case(
        "16UC1 depth",
        IMAGE,
        _image(np.arange(20, dtype=np.uint16).reshape(4, 5), "16UC1"),
        error=(ImageError, r"^unsupported image encoding '16UC1' \(5x4\); lcfusion reads .*depth"),
    ),
    Case("png", COMPRESSED, _compressed(RGB, "png"), _rgb_equals(RGB)),
    Case("jpeg", COMPRESSED, _compressed(FLAT, "jpeg"), _close_to(FLAT, 4.0)),
    Case(
        "garbage payload",
        COMPRESSED,
        _compressed(b"\xff\xd8garbage", "jpeg"),
        error=(
            ImageError,
            r"^compressed image \(format 'jpeg', 9 bytes\) stamped 12\.250000 s could not be "
            r"decoded$",
        ),
    ),
    Case(
        "compressedDepth",
        COMPRESSED,
        _png_as("16UC1; compressedDepth png"),
        error=(ImageError, r"compressed depth images are not colour images \(format '16UC1; "),
    ),
    Case("scan, leading-slash frame", SCAN, _scan_msg(_scan("/laser")), _scan_is(_scan("/laser"))),
    Case(
        "scan without intensities",
        SCAN,
        _scan_msg(_scan(intensities=False)),
        _scan_is(_scan(intensities=False)),
    ),
    Case(
        "scan, inconsistent angle_max",
        SCAN,
        _scan_msg(_scan(), angle_max=2.0),
        error=(
            ScanError,
            r"^LaserScan angle_max 2\.000000 rad disagrees with angle_min -0\.500000 \+ \(11 - 1\)"
            r" x angle_increment 0\.100000 = 0\.500000 rad$",
        ),
    ),
    Case("camera_info", INFO, _camera(CAMERA), _camera_is(tuple(CAMERA.distortion))),
    Case("camera_info, all-zero D", INFO, _camera(CAMERA, D=np.zeros(5)), _camera_is(())),
    Case(
        "camera_info, equidistant keeps four zeros",
        INFO,
        _camera(CAMERA, D=np.zeros(4), distortion_model="equidistant"),
        _camera_is((0.0, 0.0, 0.0, 0.0), DistortionModel.EQUIDISTANT),
    ),
    Case(
        "camera_info, uncalibrated K",
        INFO,
        _camera(CAMERA, K=np.zeros(9)),
        error=(
            CameraModelError,
            r"^camera_info of frame 'cam' is uncalibrated \(K is all zeros\)$",
        ),
    ),
    Case(
        "camera_info, unknown distortion model",
        INFO,
        _camera(CAMERA, distortion_model="fisheye_magic"),
        error=(
            CameraModelError,
            r"^camera_info of frame 'cam' has unknown distortion_model 'fisheye_magic', "
            r"expected one of \['plumb_bob', 'rational_polynomial', 'equidistant'\]$",
        ),
    ),
    Case(
        "ROS 2 camera_info, lower-case k and d",
        INFO,
        _ros2_camera_info,
        _camera_is(tuple(CAMERA.distortion)),
        ros2=True,
    ),
    Case(
        "TF edges, leading slashes",
        TF,
        _tf(BASE_TO_LASER, LASER_TO_CAMERA),
        _edges_are(BASE_TO_LASER, LASER_TO_CAMERA),
    ),
    Case(
        "TF edge, non-unit quaternion",
        TF,
        _tf(BASE_TO_LASER, rotation_w=3.0),
        error=(TransformError, r"^quaternion must have unit norm, got norm 3\.00372"),
    ),
    Case(
        "odometry",
        ODOM,
        lambda types: odometry_to_msg(Pose2D(1.0, -2.0, 2.5), Twist(0.3, -0.4), STAMP_S, types),
        _odometry_is(Pose2D(1.0, -2.0, 2.5), Twist(0.3, -0.4)),
    ),
]

CONVERT: dict[str, Callable[[Any], Any]] = {
    IMAGE: image_from_msg,
    COMPRESSED: compressed_image_from_msg,
    INFO: camera_from_msg,
    SCAN: scan_from_msg,
    TF: transforms_from_msg,
    ODOM: odometry_from_msg,
}


# --- the two paths ------------------------------------------------------------------------


def _rosbags_name(msgtype: str) -> str:
    package, name = msgtype.split("/")
    return f"{package}/msg/{name}"


def _live(case: Case) -> Any:
    """The case's message as a rospy subscriber receives it (genpy wire format)."""
    if not ros_available():
        pytest.skip(f"ROS 1 is not installed: {INSTALL_HINT}")
    if case.ros2:
        pytest.skip("rospy messages are ROS 1 (K/D); ROS 2 definitions come from bags only")
    sent = case.build(RospyTypes())
    buffer = io.BytesIO()
    sent.serialize(buffer)
    return type(sent)().deserialize(buffer.getvalue())


def _bag(case: Case, tmp_path: Path) -> Any:
    """The case's message written to a ROS 1 bag with rosbags, read back with BagReader."""
    path = tmp_path / "case.bag"
    msgtype = _rosbags_name(case.msgtype)
    if case.ros2:
        store = get_typestore(Stores.ROS2_HUMBLE)
        with Writer(path) as writer:
            connection = writer.add_connection("/topic", msgtype, typestore=store)
            message = case.build(TypestoreTypes(store))
            writer.write(connection, 1, store.serialize_ros1(message, msgtype))
    else:
        with BagWriter(path) as bag:
            bag.write_message("/topic", msgtype, case.build(bag.message_types), 1.0)
    with BagReader(path) as reader:
        (message,) = list(reader.messages(["/topic"]))
        return message.decode()


def _outcome(msg: Any, case: Case) -> Any:
    """The converted value, or the ``(error class, message)`` the conversion raised."""
    try:
        return CONVERT[case.msgtype](msg)
    except Exception as err:  # the table compares whatever was raised
        return (type(err), str(err))


def _comparable(value: Any) -> Any:
    """A value both paths must give identically (arrays as bytes, types as their fields)."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, LaserScan):
        return (
            value.stamp_s,
            value.frame_id,
            value.angle_min_rad,
            value.angle_increment_rad,
            value.range_min_m,
            value.range_max_m,
            _comparable(value.ranges_m),
            None if value.intensities is None else _comparable(value.intensities),
        )
    if isinstance(value, CameraModel):
        return (
            _comparable(value.K),
            _comparable(value.distortion),
            value.width_px,
            value.height_px,
            value.frame_id,
            value.distortion_model,
        )
    if isinstance(value, StampedTransform):
        matrix = value.child_to_parent.as_matrix()
        return (value.parent, value.child, _comparable(matrix), value.stamp_s)
    if isinstance(value, list | tuple):
        return tuple(_comparable(item) for item in value)
    return value


PATHS: dict[str, Callable[[Case, Path], Any]] = {
    "live": lambda case, _tmp: _live(case),
    "bag": _bag,
}


@pytest.mark.parametrize("path", sorted(PATHS))
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_each_path_converts_the_message_as_the_table_says(
    case: Case, path: str, tmp_path: Path
) -> None:
    msg = PATHS[path](case, tmp_path)
    convert = CONVERT[case.msgtype]
    if case.error is not None:
        error_class, pattern = case.error
        with pytest.raises(error_class, match=pattern):
            convert(msg)
    else:
        assert case.check is not None
        case.check(convert(msg))


@pytest.mark.parametrize("case", [c for c in CASES if not c.ros2], ids=lambda c: c.id)
def test_live_and_bag_paths_give_identical_values_and_errors(case: Case, tmp_path: Path) -> None:
    live = _comparable(_outcome(_live(case), case))
    bag = _comparable(_outcome(_bag(case, tmp_path), case))
    assert live == bag


# --- messages out: the factories build the same messages ----------------------------------

FACTORIES: dict[str, Callable[[], MessageTypes]] = {
    "rospy": RospyTypes,
    "rosbags": lambda: TypestoreTypes(ros1_typestore()),
}


def _factory(name: str) -> MessageTypes:
    if name == "rospy" and not ros_available():
        pytest.skip(f"ROS 1 is not installed: {INSTALL_HINT}")
    return FACTORIES[name]()


def _serialisable(msg: Any, msgtype: str, types: MessageTypes) -> Any:
    """Serialise ``msg`` as its library does (proving every field is set and typed)."""
    if isinstance(types, TypestoreTypes):
        types.store.serialize_ros1(msg, _rosbags_name(msgtype))
    else:
        msg.serialize(io.BytesIO())
    return msg


@pytest.mark.parametrize("factory", sorted(FACTORIES))
def test_markers_place_each_detection_at_its_distance_and_bearing(factory: str) -> None:
    types = _factory(factory)
    detections = [detection_at("espresso", 2.7, 2.0, math.pi / 2), detection_at("cup", 1.0, 1.0)]
    array = detections_to_markers(detections, 4.0, "laser", types)
    markers = _serialisable(array, "visualization_msgs/MarkerArray", types).markers
    assert [m.action for m in markers] == [3, 0, 0, 0, 0]  # DELETEALL, then ADD
    cylinder, text = markers[1], markers[2]
    assert (cylinder.pose.position.x, cylinder.pose.position.y) == pytest.approx((0.0, 2.0))
    assert cylinder.header.frame_id == "laser"
    assert text.text == "espresso 2.70 2.00 m"
    assert [m.id for m in markers[1:]] == [0, 1, 2, 3]
    assert markers[3].pose.position.x == pytest.approx(1.0)


@pytest.mark.parametrize("factory", sorted(FACTORIES))
def test_markers_show_each_track_id_label_and_velocity_in_its_frame(factory: str) -> None:
    from lcfusion.core.tracking import Track

    types = _factory(factory)
    walking = Track(3, (2.0, 1.0), (0.0, 0.5), "odom", 9, 9, 0, 0, "person", 0.8)
    standing = Track(4, (1.0, -1.0), (0.0, 0.0), "odom", 9, 9, 0, 1, None, 0.0)
    array = detections_to_markers(
        [detection_at("person", 0.9, 1.0)], 4.0, "laser", types, tracks=[walking, standing]
    )
    markers = _serialisable(array, "visualization_msgs/MarkerArray", types).markers
    text, arrow, still = markers[3:]
    assert text.text == "#3 person 0.80"
    assert text.header.frame_id == "odom"
    assert (text.pose.position.x, text.pose.position.y) == pytest.approx((2.0, 1.0))
    assert arrow.type == 0  # ARROW, along the velocity: yaw 90°, 0.5 m long
    assert arrow.scale.x == pytest.approx(0.5)
    yaw = 2.0 * math.atan2(arrow.pose.orientation.z, arrow.pose.orientation.w)
    assert yaw == pytest.approx(math.pi / 2)
    # A track at rest gets no arrow.
    assert (still.type, still.text) == (9, "#4 ? 0.00")
    assert len({m.id for m in markers[1:]}) == len(markers) - 1


@pytest.mark.parametrize("factory", sorted(FACTORIES))
def test_twist_message_carries_linear_x_and_angular_z_only(factory: str) -> None:
    types = _factory(factory)
    msg = _serialisable(twist_to_msg(Twist(0.25, -0.5), types), "geometry_msgs/Twist", types)
    assert (msg.linear.x, msg.linear.y, msg.angular.z, msg.angular.x) == (0.25, 0.0, -0.5, 0.0)


@pytest.mark.parametrize("factory", sorted(FACTORIES))
def test_stamps_round_to_the_nearest_nanosecond(factory: str) -> None:
    types = _factory(factory)
    msg = scan_to_msg(LaserScan(0.9999999999, "laser", 0.0, 0.1, 0.1, 8.0, np.ones(3)), types)
    stamp = msg.header.stamp
    secs = getattr(stamp, "sec", getattr(stamp, "secs", None))
    nanos = getattr(stamp, "nanosec", getattr(stamp, "nsecs", None))
    assert (secs, nanos) == (0, 999_999_999)


def test_a_negative_stamp_is_a_ros_error(tmp_path: Path) -> None:
    with (
        BagWriter(tmp_path / "n.bag") as writer,
        pytest.raises(RosError, match=re.escape("ROS stamps must be finite and >= 0 s, got -1")),
    ):
        writer.write_odometry(Pose2D(0.0, 0.0, 0.0), -1.0)


def test_rgb_encodings_refuse_arrays_that_are_not_rgb(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b.bag") as writer, pytest.raises(ImageError, match="RGB uint8"):
        writer.write_image(np.zeros((4, 4), np.uint8), 1.0, encoding="bayer_rggb8")
