"""ROS 2 bags (rosbag2, SQLite and MCAP) read like ROS 1 bags, from any of their path forms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import CAMERA, write_scene_bag
from tests.e2e.golden_bags import ros2_twin

from lcfusion.adapters.ros.messages import camera_from_msg, image_from_msg, scan_from_msg
from lcfusion.adapters.rosbag import BagReader, bag_info
from lcfusion.adapters.rosbag.reader import resolve_bag_path
from lcfusion.errors import BagError

STORAGES = {"sqlite3": ("ros2-sqlite", ".db3"), "mcap": ("ros2-mcap", ".mcap")}


@pytest.fixture(scope="module")
def ros1_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_scene_bag(tmp_path_factory.mktemp("ros1") / "scene.bag", n_scans=4).path


@pytest.fixture(scope="module", params=sorted(STORAGES))
def twin(
    request: pytest.FixtureRequest, ros1_bag: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[str, Path]:
    storage: str = request.param
    return storage, ros2_twin(ros1_bag, tmp_path_factory.mktemp("ros2") / "scene", storage)


def _forms(folder: Path, suffix: str) -> list[Path]:
    """The folder, its metadata.yaml and its one storage file."""
    return [folder, folder / "metadata.yaml", next(folder.glob(f"*{suffix}"))]


def test_every_path_form_of_a_rosbag2_bag_opens_the_same_topics(twin: tuple[str, Path]) -> None:
    storage, folder = twin
    bag_format, suffix = STORAGES[storage]
    seen = []
    for path in _forms(folder, suffix):
        with BagReader(path) as reader:
            assert reader.format == bag_format
            assert reader.ros_version == 2
            seen.append((reader.topics(), reader.message_count, reader.start_s, reader.end_s))
    assert seen[0] == seen[1] == seen[2]


def test_a_rosbag2_bag_decodes_to_the_ros1_bags_scans_images_and_camera(
    ros1_bag: Path, twin: tuple[str, Path]
) -> None:
    def decoded(path: Path) -> list[object]:
        out: list[object] = []
        with BagReader(path) as reader:
            for message in reader.messages(["/scan", "/camera/image_raw", "/camera/camera_info"]):
                msg = message.decode()
                if message.topic == "/scan":
                    out.append(scan_from_msg(msg).ranges_m)
                elif message.topic == "/camera/image_raw":
                    out.append(image_from_msg(msg))
                else:
                    camera = camera_from_msg(msg)
                    out.append(np.concatenate([camera.K.reshape(-1), camera.distortion]))
                out.append(message.log_time_s)
        return out

    ros1, ros2 = decoded(ros1_bag), decoded(twin[1])
    assert len(ros1) == len(ros2) == 4 * 3 * 2
    for a, b in zip(ros1, ros2, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # camera_info's lower-case k and d of ROS 2 read back as the scene's camera.
    cameras = [np.asarray(x) for x in ros2 if np.asarray(x).shape == (9,)]
    assert len(cameras) == 4
    for k in cameras:
        np.testing.assert_array_equal(k, CAMERA.K.reshape(-1))


def test_types_are_spelled_as_the_bags_ros_version_spells_them(
    ros1_bag: Path, twin: tuple[str, Path]
) -> None:
    with BagReader(ros1_bag) as ros1, BagReader(twin[1]) as ros2:
        assert ros1.type_name("sensor_msgs/msg/LaserScan") == "sensor_msgs/LaserScan"
        assert ros2.type_name("sensor_msgs/msg/LaserScan") == "sensor_msgs/msg/LaserScan"
        info1, info2 = bag_info(ros1), bag_info(ros2)
    assert (info1["format"], info2["format"]) == ("ros1", STORAGES[twin[0]][0])
    assert info1["selected"] == info2["selected"]
    for key in ("start", "end", "duration_s", "message_count"):
        assert info1[key] == pytest.approx(info2[key], abs=1e-9)


def test_a_folder_without_metadata_yaml_is_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"folder without metadata\.yaml"):
        BagReader(tmp_path)


def test_a_rosbag2_folder_without_storage_file_is_named(tmp_path: Path) -> None:
    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n", "utf-8")
    with pytest.raises(BagError, match=r"holds no \.mcap or \.db3 storage file"):
        BagReader(tmp_path)


def test_a_missing_bag_names_the_path_forms_it_accepts(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"bag not found: .*rosbag2 folder, its metadata.yaml"):
        resolve_bag_path(tmp_path / "none.mcap")


def test_a_file_that_is_not_mcap_is_a_bag_error_naming_it(tmp_path: Path) -> None:
    fake = tmp_path / "fake.mcap"
    fake.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match=r"cannot read bag .*fake\.mcap"):
        BagReader(fake)


def test_a_rosbag2_folder_named_like_a_ros1_bag_still_reads_as_rosbag2(tmp_path: Path) -> None:
    bag = write_scene_bag(tmp_path / "run.bag", n_scans=2, bag_format="ros2-mcap")
    with BagReader(bag.path) as reader:
        assert reader.format == "ros2-mcap"
        assert len(list(reader.messages(["/scan"]))) == 2


def test_a_ros1_bag_without_the_bag_suffix_is_a_bag_error_saying_to_rename_it(
    ros1_bag: Path, tmp_path: Path
) -> None:
    copy = tmp_path / "scene.rosbag"
    copy.write_bytes(ros1_bag.read_bytes())
    with pytest.raises(BagError, match=r"without the \.bag suffix"):
        BagReader(copy)
