"""The ROS 1 bag adapter: writing, reading back, topic selection, errors, and the real bags.

Message conversions (encodings, malformed messages) are the message layer's table, run on the
bag path too: ``tests/adapters/ros/test_ros1_messages.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import LASER_TO_CAMERA, scene_image, write_scene_bag

from lcfusion.adapters.rosbag import (
    BagReader,
    BagWriter,
    bag_info,
    camera_from_msg,
    compressed_image_from_msg,
    image_from_msg,
    odometry_from_msg,
    scan_from_msg,
    select_topics,
    transforms_from_msg,
)
from lcfusion.core.tf_tree import TfTree
from lcfusion.core.types import CameraModel, LaserScan, Pose2D, Transform3D, Twist
from lcfusion.errors import BagError

BAGS = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "bags"


def _decoded(path: Path, topic: str) -> list[object]:
    with BagReader(path) as reader:
        return [m.decode() for m in reader.messages([topic])]


def test_scan_round_trips_through_a_written_bag(tmp_path: Path) -> None:
    scan = LaserScan(
        12.5, "laser", -1.0, 0.01, 0.1, 8.0, np.linspace(0.5, 7.5, 201), np.arange(201.0)
    )
    with BagWriter(tmp_path / "s.bag") as writer:
        writer.write_scan(scan)
    (msg,) = _decoded(tmp_path / "s.bag", "/scan")
    back = scan_from_msg(msg)
    assert back.stamp_s == pytest.approx(12.5)
    assert back.frame_id == "laser"
    assert back.n_beams == 201
    np.testing.assert_allclose(back.ranges_m, scan.ranges_m, rtol=1e-6)  # float32 on disk
    assert back.intensities is not None
    assert back.angle_increment_rad == pytest.approx(0.01, rel=1e-6)


@pytest.mark.parametrize(
    "encoding", ["rgb8", "bgr8", "bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8"]
)
def test_written_colour_encodings_read_back_as_the_same_rgb(tmp_path: Path, encoding: str) -> None:
    image = np.zeros((40, 60, 3), np.uint8)
    image[...] = (200, 100, 30)  # flat colour: demosaicing is exact away from the border
    with BagWriter(tmp_path / "i.bag") as writer:
        writer.write_image(image, 1.0, encoding=encoding)
    (msg,) = _decoded(tmp_path / "i.bag", "/camera/image_raw")
    rgb = image_from_msg(msg)
    assert rgb.shape == (40, 60, 3)
    assert rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[5:-5, 5:-5], image[5:-5, 5:-5])


@pytest.mark.parametrize("fmt", ["jpeg", "png"])
def test_written_compressed_images_read_back(tmp_path: Path, fmt: str) -> None:
    image = scene_image()
    with BagWriter(tmp_path / "c.bag") as writer:
        writer.write_compressed_image(image, 1.0, fmt=fmt)
    (msg,) = _decoded(tmp_path / "c.bag", "/camera/image_raw/compressed")
    rgb = compressed_image_from_msg(msg)
    assert rgb.shape == image.shape
    mean_error_limit = 0.0 if fmt == "png" else 4.0  # png is lossless
    assert np.abs(rgb.astype(int) - image.astype(int)).mean() <= mean_error_limit


def test_written_camera_info_reads_back_as_the_camera_model(tmp_path: Path) -> None:
    camera = CameraModel.from_intrinsics(
        610.0,
        612.0,
        330.5,
        241.0,
        640,
        480,
        distortion=(0.1, -0.2, 0.001, 0.002, 0.05),
        frame_id="/cam_optical",
    )
    with BagWriter(tmp_path / "k.bag") as writer:
        writer.write_camera_info(camera, 3.0)
    (msg,) = _decoded(tmp_path / "k.bag", "/camera/camera_info")
    back = camera_from_msg(msg)
    np.testing.assert_allclose(back.K, camera.K)
    np.testing.assert_allclose(back.distortion, camera.distortion)
    assert (back.width_px, back.height_px, back.frame_id) == (640, 480, "cam_optical")


def test_written_odometry_gives_the_planar_pose_and_zero_twist(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "o.bag") as writer:
        writer.write_odometry(Pose2D(1.5, -2.0, 2.5), 1.0)
    (msg,) = _decoded(tmp_path / "o.bag", "/odom")
    pose, twist = odometry_from_msg(msg)
    assert (pose.x_m, pose.y_m) == (1.5, -2.0)
    assert pose.theta_rad == pytest.approx(2.5)
    assert twist == Twist()


def test_tf_static_gives_back_the_laser_to_camera_transform(tmp_path: Path) -> None:
    base_to_laser = Transform3D.from_rpy(0.0, 0.0, 0.3, [0.2, 0.0, 0.3], "laser", "base_link")
    base_to_camera = base_to_laser.compose(LASER_TO_CAMERA.inverse())
    with BagWriter(tmp_path / "tf.bag") as writer:
        writer.write_transforms([base_to_laser], 1.0, static=True)
        writer.write_transforms([base_to_camera], 1.0, static=False)
    tree = TfTree()
    for topic, static in (("/tf_static", True), ("/tf", False)):
        for msg in _decoded(tmp_path / "tf.bag", topic):
            for edge in transforms_from_msg(msg):
                tree.set_transform(edge.parent, edge.child, edge.child_to_parent, 1.0, static)
    found = tree.lookup("laser", "camera_optical")
    np.testing.assert_allclose(found.as_matrix(), LASER_TO_CAMERA.as_matrix(), atol=1e-9)


def test_select_topics_auto_detects_and_honours_overrides(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=2)
    with BagReader(bag.path) as reader:
        chosen = select_topics(reader)
        assert chosen.as_dict() == {
            "scan": "/scan",
            "image": "/camera/image_raw",
            "camera_info": "/camera/camera_info",
        }
        assert chosen.tf == ("/tf_static",)
        with pytest.raises(BagError, match="scan topic '/nope' is not in"):
            select_topics(reader, scan_topic="/nope")
        with pytest.raises(
            BagError, match="image topic '/scan' has type sensor_msgs/LaserScan, expected"
        ):
            select_topics(reader, image_topic="/scan")


def test_bag_info_of_a_written_bag(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=11, scan_period_s=0.1)
    with BagReader(bag.path) as reader:
        info = bag_info(reader)
    topics = {t["name"]: t for t in info["topics"]}  # type: ignore[attr-defined]
    assert topics["/scan"]["type"] == "sensor_msgs/LaserScan"
    assert topics["/scan"]["count"] == 11
    assert topics["/scan"]["rate_hz"] == pytest.approx(10.0)
    assert topics["/tf_static"]["rate_hz"] is None
    assert info["duration_s"] == pytest.approx(1.01)
    assert info["selected"] == {
        "scan": "/scan",
        "image": "/camera/image_raw",
        "camera_info": "/camera/camera_info",
    }


def test_time_window_limits_the_messages(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=10, t0_s=100.0)
    with BagReader(bag.path) as reader:
        stamps = [m.log_time_s for m in reader.messages(["/scan"], 100.25, 100.55)]
    assert stamps == pytest.approx([100.3, 100.4, 100.5])


def test_truncated_bag_raises_bag_error_naming_the_cause(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=5)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(bag.path.read_bytes()[: bag.path.stat().st_size // 2])
    with pytest.raises(BagError, match=r"cut\.bag.*looks truncated"):
        BagReader(cut)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "not a ROS 1 v2.0 bag"),
        (b"#ROSRECORD V1.2\nxxxx", r"ROS 1\.2 bags are not supported"),
        (b"hello world, not a bag", "not a ROS 1 v2.0 bag"),
    ],
)
def test_files_that_are_not_bags_raise_bag_error(
    tmp_path: Path, content: bytes, match: str
) -> None:
    path = tmp_path / "x.bag"
    path.write_bytes(content)
    with pytest.raises(BagError, match=match):
        BagReader(path)


def test_missing_file_raises_bag_error(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="bag not found"):
        BagReader(tmp_path / "none.bag")


def test_writer_refuses_to_overwrite(tmp_path: Path) -> None:
    (tmp_path / "a.bag").write_bytes(b"x")
    with pytest.raises(BagError, match="cannot create bag"):
        BagWriter(tmp_path / "a.bag")


# -- real bags ------------------------------------------------------------------------------

REAL_BAGS = {
    # file: (topic → (type, count)), selected scan topic
    "leg_tracker/demo_stationary_simple_environment.bag": (
        {"/scan": ("sensor_msgs/LaserScan", 1265)},
        "/scan",
    ),
    "leg_tracker/negative_2.bag": (
        {
            "/left_scan": ("sensor_msgs/LaserScan", 435),
            "/rear_scan": ("sensor_msgs/LaserScan", 435),
            "/right_scan": ("sensor_msgs/LaserScan", 434),
        },
        "/left_scan",
    ),
    "leg_tracker/positive_2_extracted.bag": (
        {
            "/leg_cluster_positions": ("geometry_msgs/PoseArray", 83),
            "/training_scan": ("sensor_msgs/LaserScan", 83),
            "/visualization_marker_array": ("visualization_msgs/MarkerArray", 83),
        },
        "/training_scan",
    ),
    "ccny_scan_tools/demo_indexfixed.bag": ({"/scan": ("sensor_msgs/LaserScan", 360)}, "/scan"),
}


@pytest.fixture
def bags(shared_data: Path) -> Path:
    return shared_data / "bags"


@pytest.mark.parametrize("name", sorted(REAL_BAGS))
def test_real_bags_are_described_correctly(bags: Path, name: str) -> None:
    expected, scan_topic = REAL_BAGS[name]
    with BagReader(bags / name) as reader:
        info = bag_info(reader)
    got = {t["name"]: (t["type"], t["count"]) for t in info["topics"]}  # type: ignore[attr-defined]
    assert got == expected
    assert info["selected"] == {"scan": scan_topic, "image": None, "camera_info": None}


def test_real_bag_rates_come_from_header_stamps(bags: Path) -> None:
    with BagReader(bags / "leg_tracker/demo_stationary_simple_environment.bag") as reader:
        info = bag_info(reader)
    (scan,) = info["topics"]  # type: ignore[misc]
    assert scan["rate_hz"] == pytest.approx(10.0, abs=0.1)
    assert scan["rate_source"] == "header"
    assert info["duration_s"] == pytest.approx(126.0, abs=0.1)


def test_old_ccny_bag_is_read_through_the_ros1_typestore(bags: Path) -> None:
    with BagReader(bags / "ccny_scan_tools/demo_indexfixed.bag") as reader:
        assert reader.fallback
        first = next(reader.messages(["/scan"]))
        scan = scan_from_msg(first.decode())
    assert scan.frame_id == "laser"  # the 2010 "/laser" normalised
    assert scan.n_beams == 681
    assert scan.range_max_m == pytest.approx(5.6)


def test_original_ccny_bag_assertion_becomes_a_bag_error(bags: Path) -> None:
    with pytest.raises(BagError, match=r"demo\.bag: its chunk index is inconsistent.*reindex"):
        BagReader(bags / "ccny_scan_tools/demo.bag")


def test_rate_is_the_sensor_rate_even_when_an_extracted_bag_has_gaps(bags: Path) -> None:
    # positive_1: 7.5 Hz scans cut into segments; the log times span under 0.5 s.
    with BagReader(bags / "leg_tracker/positive_1_extracted.bag") as reader:
        info = bag_info(reader)
    topics = {t["name"]: t for t in info["topics"]}  # type: ignore[attr-defined]
    scan = topics["/training_scan"]
    assert scan["rate_hz"] == pytest.approx(7.5, abs=0.05)
    assert scan["mean_rate_hz"] < 4.0
    assert scan["rate_source"] == "header"
    assert topics["/leg_cluster_positions"]["rate_source"] == "log"  # its stamps are all 0
