"""The MCAP result writer against the real ``mcap`` reader: channels, times, frames' tree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import CAMERA, EXTRINSIC, scene_image, scene_scan
from tests.mcap_files import McapMessage, read_mcap

from lcfusion.adapters.foxglove import McapResultWriter
from lcfusion.app.pipeline import LocalisationDetector
from lcfusion.core.frames import FrameRecord, SensorFrame
from lcfusion.core.types import Pose2D, Transform3D
from lcfusion.errors import FormatError

LASER_ON_BASE = Transform3D(np.eye(3), np.array([0.2, 0.0, 0.3]), "laser", "base_link")


def _frame(stamp_s: float, camera: bool = True, pose: bool = False) -> SensorFrame:
    return SensorFrame(
        stamp_s,
        scene_scan(stamp_s),
        image=scene_image() if camera else None,
        image_stamp_s=stamp_s + 0.01 if camera else None,
        pose=Pose2D(stamp_s, 0.0, 0.1) if pose else None,
        camera=CAMERA if camera else None,
        extrinsic=EXTRINSIC if camera else None,
    )


def _write(writer: McapResultWriter, frame: SensorFrame, picture: bool = True) -> None:
    result = LocalisationDetector()(frame)
    drawn = np.zeros((8, 8, 3), np.uint8) if picture else None
    writer.write(frame, FrameRecord(result, image_stamp_s=frame.image_stamp_s), drawn)


def _on(messages: list[McapMessage], topic: str) -> list[McapMessage]:
    return [m for m in messages if m.topic == topic]


def test_each_frame_becomes_json_messages_of_foxglove_schemas_at_its_scan_stamp(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    writer = McapResultWriter(path)
    for stamp in (10.0, 10.1, 10.2):
        _write(writer, _frame(stamp))
    writer.close()
    messages = read_mcap(path)
    schemas = {m.topic: m.schema for m in messages}
    assert schemas == {
        "/tf": "foxglove.FrameTransform",
        "/scan": "foxglove.LaserScan",
        "/lcfusion/detections": "foxglove.SceneUpdate",
        "/camera/image": "foxglove.CompressedImage",
        "/lcfusion/image_annotations": "foxglove.ImageAnnotations",
        "/lcfusion/annotated_image": "foxglove.CompressedImage",
    }
    assert {(m.schema_encoding, m.message_encoding) for m in messages} == {("jsonschema", "json")}
    for topic in schemas:
        assert [m.log_time_ns for m in _on(messages, topic)] == [
            10_000_000_000,
            10_100_000_000,
            10_200_000_000,
        ], topic
    log_times = [m.log_time_ns for m in messages]
    assert log_times == sorted(log_times)
    # The images carry the image's stamp (their annotations too: the e2e tests), so that
    # Foxglove's image panel pairs them.
    for topic in ("/camera/image", "/lcfusion/annotated_image"):
        assert _on(messages, topic)[0].data["timestamp"] == {"sec": 10, "nsec": 10_000_000}
    (edge, *_) = _on(messages, "/tf")
    assert (edge.data["parent_frame_id"], edge.data["child_frame_id"]) == (
        "laser",
        "camera_optical",
    )


def test_a_frame_stamped_before_the_previous_one_is_logged_at_the_previous_time(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    writer = McapResultWriter(path)
    for stamp in (5.0, 4.9, 5.2):
        _write(writer, _frame(stamp, camera=False), picture=False)
    writer.close()
    scenes = _on(read_mcap(path), "/lcfusion/detections")
    assert [m.log_time_ns for m in scenes] == [5_000_000_000, 5_000_000_000, 5_200_000_000]
    assert [m.data["entities"][0]["timestamp"]["nsec"] for m in scenes] == [
        0,
        900_000_000,
        200_000_000,
    ]


def test_mounts_and_the_pose_connect_the_laser_to_the_odometry_frame(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    writer = McapResultWriter(path, static_transforms=[LASER_ON_BASE])
    _write(writer, _frame(1.0, pose=True))
    writer.close()
    messages = read_mcap(path)
    edges = {m.data["child_frame_id"]: m.data["parent_frame_id"] for m in _on(messages, "/tf")}
    assert edges == {"laser": "base_link", "base_link": "odom", "camera_optical": "laser"}
    (pose,) = _on(messages, "/odom_pose")
    assert pose.schema == "foxglove.PoseInFrame"
    assert pose.data["frame_id"] == "odom"
    assert pose.data["pose"]["position"]["x"] == pytest.approx(1.0)


def test_a_mount_that_places_the_camera_replaces_the_frames_extrinsic(tmp_path: Path) -> None:
    camera_on_base = LASER_ON_BASE.compose(EXTRINSIC.laser_to_camera.inverse())
    path = tmp_path / "run.mcap"
    writer = McapResultWriter(path, static_transforms=[LASER_ON_BASE, camera_on_base])
    _write(writer, _frame(1.0))
    writer.close()
    parents = [
        (m.data["child_frame_id"], m.data["parent_frame_id"])
        for m in read_mcap(path)
        if m.topic == "/tf"
    ]
    assert parents == [("laser", "base_link"), ("camera_optical", "base_link")]


def test_a_file_closed_part_way_is_a_complete_mcap_with_the_frames_so_far(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    writer = McapResultWriter(path)
    _write(writer, _frame(1.0, camera=False), picture=False)
    writer.close()
    writer.close()  # idempotent: the bag run and the demo may both reach it
    assert len(_on(read_mcap(path), "/lcfusion/detections")) == 1
    with pytest.raises(FormatError, match=r"run\.mcap is closed"):
        _write(writer, _frame(2.0, camera=False))


def test_an_unused_writer_still_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    McapResultWriter(path).close()
    assert read_mcap(path) == []


def test_a_folder_or_a_path_below_a_file_is_refused_naming_it(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=rf"cannot open MCAP file {tmp_path} for writing"):
        McapResultWriter(tmp_path)
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    with pytest.raises(FormatError, match=r"cannot open MCAP file .*file\.txt/run\.mcap"):
        McapResultWriter(blocker / "run.mcap")
