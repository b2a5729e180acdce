"""Writing ROS 2 bags (rosbag2 with SQLite or MCAP storage), read back with rosbags' AnyReader.

Each ROS 2 format gets one bag with a scan, an rgb8 image, a camera_info, an odometry, a
``/tf`` and a ``/tf_static`` edge; the tests decode it with the one message layer and compare
with what was written. The ROS 1 writer's own tests are ``tests/adapters/test_rosbag.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection, ConnectionExtRosbag2, QosDurability
from rosbags.typesys import Stores, get_typestore
from tests.bag_scenes import CAMERA, LASER_TO_CAMERA, scene_image, scene_scan

from lcfusion.adapters.ros.messages import (
    camera_from_msg,
    image_from_msg,
    odometry_from_msg,
    scan_from_msg,
    stamp_of,
    transforms_from_msg,
)
from lcfusion.adapters.rosbag import BAG_FORMATS, BagReader, BagWriter
from lcfusion.adapters.rosbag.recorder import FrameBagRecorder
from lcfusion.core.frames import SensorFrame
from lcfusion.core.types import CameraModel, LaserScan, Pose2D, Transform3D, Twist
from lcfusion.errors import BagError

ROS2_FORMATS = ("ros2-sqlite", "ros2-mcap")
SUFFIX = {"ros2-sqlite": ".db3", "ros2-mcap": ".mcap"}

# Header stamps in integer nanoseconds (the writer takes seconds; each must come back exact).
SCAN_NS = 1_234_000_000_567
IMAGE_NS = 1_234_010_000_001
CAMERA_NS = 1_234_020_000_999
ODOM_NS = 1_234_030_000_123
TF_NS = 1_234_040_000_042
TF_STATIC_NS = 1_234_000_000_009
NAN_BEAMS = (0, 7, 90, 180)

CAMERA_WITH_DISTORTION = CameraModel.from_intrinsics(
    610.0,
    612.0,
    330.5,
    241.0,
    640,
    480,
    distortion=(0.1, -0.2, 0.001, 0.002, 0.05),
    frame_id="camera_optical",
)
POSE = Pose2D(1.5, -2.0, 2.5)
ODOM_TO_BASE = Transform3D.from_rpy(0.0, 0.0, 0.7, [3.0, -1.0, 0.0], "base_link", "odom")
CAMERA_TO_LASER = LASER_TO_CAMERA.inverse()


def _scan_with_nans() -> LaserScan:
    scan = scene_scan(SCAN_NS / 1e9)
    ranges = scan.ranges_m.copy()
    ranges[list(NAN_BEAMS)] = np.nan
    return LaserScan(
        scan.stamp_s,
        scan.frame_id,
        scan.angle_min_rad,
        scan.angle_increment_rad,
        scan.range_min_m,
        scan.range_max_m,
        ranges,
        np.arange(ranges.size, dtype=np.float64),
    )


@dataclass(frozen=True)
class Decoded:
    """What a ROS 2 bag holds, decoded: per topic, (log time ns, message) in bag order."""

    folder: Path
    connections: dict[str, Connection]
    messages: dict[str, list[tuple[int, Any]]]


def _read(folder: Path) -> Decoded:
    messages: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        connections = {c.topic: c for c in reader.connections}
        for connection, log_ns, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)
            messages.setdefault(connection.topic, []).append((log_ns, decoded))
    return Decoded(folder, connections, messages)


@pytest.fixture(scope="module", params=ROS2_FORMATS)
def ros2_bag(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Decoded:
    """One bag of every message the writer builds, in the format of the parameter."""
    folder = tmp_path_factory.mktemp("bags") / request.param
    with BagWriter(folder, request.param) as writer:
        writer.write_transforms([CAMERA_TO_LASER], TF_STATIC_NS / 1e9, static=True)
        writer.write_scan(_scan_with_nans())
        writer.write_image(scene_image(), IMAGE_NS / 1e9)
        writer.write_camera_info(CAMERA_WITH_DISTORTION, CAMERA_NS / 1e9)
        writer.write_odometry(POSE, ODOM_NS / 1e9)
        writer.write_transforms([ODOM_TO_BASE], TF_NS / 1e9)
    return _read(folder)


def _only(bag: Decoded, topic: str, stamp_ns: int) -> Any:
    """The one message on ``topic``, checked to be logged and stamped at ``stamp_ns``."""
    ((log_ns, msg),) = bag.messages[topic]
    assert log_ns == stamp_ns
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp_ns, 10**9)
    assert stamp_of(msg) == pytest.approx(stamp_ns / 1e9, abs=1e-9)
    return msg


def test_ros2_bag_is_a_folder_of_metadata_and_one_storage_file_of_its_format(
    ros2_bag: Decoded,
) -> None:
    folder = ros2_bag.folder
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["metadata.yaml", f"{folder.name}{SUFFIX[folder.name]}"]
    )


def test_ros2_bag_embeds_the_humble_definitions_with_cdr_serialisation(ros2_bag: Decoded) -> None:
    types = {topic: c.msgtype for topic, c in ros2_bag.connections.items()}
    assert types == {
        "/scan": "sensor_msgs/msg/LaserScan",
        "/camera/image_raw": "sensor_msgs/msg/Image",
        "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
        "/odom": "nav_msgs/msg/Odometry",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
    }
    for connection in ros2_bag.connections.values():
        assert isinstance(connection.ext, ConnectionExtRosbag2)
        assert connection.ext.serialization_format == "cdr"
    assert "float64[9] k" in ros2_bag.connections["/camera/camera_info"].msgdef.data


def test_scan_round_trips_ranges_with_nan_beams_and_the_nanosecond_stamp(
    ros2_bag: Decoded,
) -> None:
    written = _scan_with_nans()
    msg = _only(ros2_bag, "/scan", SCAN_NS)
    assert not hasattr(msg.header, "seq")  # ROS 2 headers have none
    back = scan_from_msg(msg)
    np.testing.assert_array_equal(np.flatnonzero(np.isnan(back.ranges_m)), NAN_BEAMS)
    # float32 on disk
    np.testing.assert_array_equal(back.ranges_m, written.ranges_m.astype(np.float32))
    assert back.intensities is not None
    np.testing.assert_array_equal(back.intensities, np.arange(written.n_beams))
    assert back.frame_id == written.frame_id
    assert back.angle_min_rad == pytest.approx(written.angle_min_rad, rel=1e-6)
    assert back.angle_increment_rad == pytest.approx(written.angle_increment_rad, rel=1e-6)
    assert (back.range_min_m, back.range_max_m) == pytest.approx((0.05, 10.0), rel=1e-6)


def test_rgb8_image_round_trips_pixel_exact(ros2_bag: Decoded) -> None:
    msg = _only(ros2_bag, "/camera/image_raw", IMAGE_NS)
    assert (msg.encoding, msg.header.frame_id) == ("rgb8", "camera_optical")
    np.testing.assert_array_equal(image_from_msg(msg), scene_image())


def test_camera_info_round_trips_k_and_d_in_the_ros2_spelling(ros2_bag: Decoded) -> None:
    msg = _only(ros2_bag, "/camera/camera_info", CAMERA_NS)
    np.testing.assert_array_equal(msg.r, np.eye(3).reshape(-1))
    np.testing.assert_array_equal(msg.p.reshape(3, 4)[:, :3], CAMERA_WITH_DISTORTION.K)
    back = camera_from_msg(msg)
    np.testing.assert_array_equal(back.K, CAMERA_WITH_DISTORTION.K)
    np.testing.assert_array_equal(back.distortion, CAMERA_WITH_DISTORTION.distortion)
    assert (back.width_px, back.height_px, back.frame_id) == (640, 480, "camera_optical")
    assert back.distortion_model is CAMERA_WITH_DISTORTION.distortion_model


def test_odometry_round_trips_the_planar_pose_and_zero_twist(ros2_bag: Decoded) -> None:
    msg = _only(ros2_bag, "/odom", ODOM_NS)
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    pose, twist = odometry_from_msg(msg)
    assert (pose.x_m, pose.y_m) == (POSE.x_m, POSE.y_m)
    assert pose.theta_rad == pytest.approx(POSE.theta_rad, abs=1e-12)
    assert twist == Twist()


@pytest.mark.parametrize(
    ("topic", "stamp_ns", "written"),
    [("/tf", TF_NS, ODOM_TO_BASE), ("/tf_static", TF_STATIC_NS, CAMERA_TO_LASER)],
)
def test_tf_and_tf_static_round_trip_the_edge(
    ros2_bag: Decoded, topic: str, stamp_ns: int, written: Transform3D
) -> None:
    ((log_ns, msg),) = ros2_bag.messages[topic]
    assert log_ns == stamp_ns
    (edge,) = transforms_from_msg(msg)
    assert (edge.parent, edge.child) == (written.target, written.source)
    assert edge.stamp_s == pytest.approx(stamp_ns / 1e9, abs=1e-9)
    np.testing.assert_allclose(edge.child_to_parent.as_matrix(), written.as_matrix(), atol=1e-12)


def test_tf_static_is_offered_transient_local_and_other_topics_keep_the_default_qos(
    ros2_bag: Decoded,
) -> None:
    qos = {}
    for topic, connection in ros2_bag.connections.items():
        assert isinstance(connection.ext, ConnectionExtRosbag2)
        qos[topic] = connection.ext.offered_qos_profiles
    (latched,) = qos.pop("/tf_static")
    assert latched.durability is QosDurability.TRANSIENT_LOCAL
    assert latched.depth == 1
    assert all(profiles == [] for profiles in qos.values())


def test_default_and_ros1_formats_write_the_same_ros1_bag_with_ros1_fields(
    tmp_path: Path,
) -> None:
    default, ros1 = tmp_path / "default.bag", tmp_path / "ros1.bag"
    with BagWriter(default) as default_writer, BagWriter(ros1, "ros1") as ros1_writer:
        for writer in (default_writer, ros1_writer):
            writer.write_camera_info(CAMERA, 3.0)
            writer.write_camera_info(CAMERA, 3.5)
    assert ros1.read_bytes().startswith(b"#ROSBAG V2.0\n")
    assert default.read_bytes() == ros1.read_bytes()
    with BagReader(ros1) as reader:
        infos = [m.decode() for m in reader.messages(["/camera/camera_info"])]
    assert [msg.header.seq for msg in infos] == [0, 1]
    np.testing.assert_array_equal(infos[0].K, CAMERA.K.reshape(-1))


def test_unknown_format_is_a_bag_error_naming_the_allowed_formats(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"unknown bag format 'ros3'.*ros1, ros2-sqlite, ros2-mcap"):
        BagWriter(tmp_path / "x", "ros3")
    assert not (tmp_path / "x").exists()
    assert ("ros1", *ROS2_FORMATS) == BAG_FORMATS


@pytest.mark.parametrize("bag_format", ROS2_FORMATS)
def test_ros2_writer_refuses_an_existing_folder(tmp_path: Path, bag_format: str) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match=r"cannot create bag .*bag: .*exists already"):
        BagWriter(tmp_path / "bag", bag_format)


@pytest.mark.parametrize("bag_format", ROS2_FORMATS)
def test_ros2_writer_cannot_create_a_folder_under_a_file(tmp_path: Path, bag_format: str) -> None:
    (tmp_path / "file").write_bytes(b"x")
    with pytest.raises(BagError, match="cannot create bag"):
        BagWriter(tmp_path / "file" / "bag", bag_format)


def test_frame_recorder_writes_a_ros2_mcap_bag_of_the_frames(tmp_path: Path) -> None:
    laser_to_base = Transform3D.from_rpy(0.0, 0.0, 0.0, [0.2, 0.0, 0.3], "laser", "base_link")
    frame = SensorFrame(
        stamp_s=2.0,
        scan=scene_scan(2.0),
        image=scene_image(),
        image_stamp_s=2.01,
        pose=POSE,
        camera=CAMERA,
    )
    recorder = FrameBagRecorder(tmp_path / "sim", [laser_to_base], "base_link", "ros2-mcap")
    recorder.write(frame)
    recorder.close()
    bag = _read(tmp_path / "sim")
    assert (tmp_path / "sim" / "sim.mcap").is_file()
    assert {topic: len(items) for topic, items in bag.messages.items()} == {
        "/tf_static": 1,
        "/scan": 1,
        "/odom": 1,
        "/tf": 1,
        "/camera/image_raw": 1,
        "/camera/camera_info": 1,
    }
    ((_, tf_msg),) = bag.messages["/tf"]
    (edge,) = transforms_from_msg(tf_msg)
    assert (edge.parent, edge.child) == ("odom", "base_link")
    np.testing.assert_allclose(edge.child_to_parent.translation_m, [POSE.x_m, POSE.y_m, 0.0])
    ((_, info),) = bag.messages["/camera/camera_info"]
    np.testing.assert_array_equal(camera_from_msg(info).K, CAMERA.K)
