"""Cross-check with Debian's real ROS 1 tools: bags written by ``rosbag`` read identically here,
and bags written by :class:`BagWriter` read back in ``rosbag`` (which checks the md5sums)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from tests.bag_scenes import CAMERA, LASER_TO_CAMERA, scene_image, scene_scan
from tests.fakes import FakeClassifier

from lcfusion.adapters.rosbag import (
    BagReader,
    BagWriter,
    camera_from_msg,
    image_from_msg,
    scan_from_msg,
    transforms_from_msg,
)
from lcfusion.app.bag_run import BagRunOptions
from lcfusion.app.bootstrap import detect_bag
from lcfusion.core.types import Prediction, UInt8Image

DEBIAN_ROSBAG = Path("/usr/lib/python3/dist-packages/rosbag")
SYSTEM_PYTHON = Path("/usr/bin/python3")
TOOL = Path(__file__).with_name("debian_rosbag_tool.py")

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(
        not (DEBIAN_ROSBAG.is_dir() and SYSTEM_PYTHON.is_file()),
        reason="Debian's python3-rosbag is not installed (scripts/install-ros.sh installs it)",
    ),
]

N = 3
T0 = 500.0


def _spec() -> list[dict[str, object]]:
    image = scene_image()
    edge = LASER_TO_CAMERA.inverse()
    spec: list[dict[str, object]] = [
        {
            "kind": "tf_static",
            "stamp": T0,
            "frame_id": edge.target,
            "child_frame_id": edge.source,
            "translation": edge.translation_m.tolist(),
            "rotation": edge.as_quaternion().tolist(),
        }
    ]
    for k in range(N):
        t = T0 + 0.1 * k
        scan = scene_scan(t)
        spec.append(
            {
                "kind": "camera_info",
                "stamp": t,
                "frame_id": CAMERA.frame_id,
                "width": CAMERA.width_px,
                "height": CAMERA.height_px,
                "distortion_model": "plumb_bob",
                "D": [0.0] * 5,
                "K": CAMERA.K.reshape(-1).tolist(),
            }
        )
        spec.append(
            {
                "kind": "scan",
                "stamp": t,
                "frame_id": scan.frame_id,
                "angle_min": scan.angle_min_rad,
                "angle_max": scan.angle_max_rad,
                "angle_increment": scan.angle_increment_rad,
                "range_min": scan.range_min_m,
                "range_max": scan.range_max_m,
                "ranges": scan.ranges_m.astype(np.float32).tolist(),
            }
        )
        spec.append(
            {
                "kind": "image",
                "stamp": t + 0.01,
                "frame_id": CAMERA.frame_id,
                "width": image.shape[1],
                "height": image.shape[0],
                "encoding": "rgb8",
                "step": image.shape[1] * 3,
                "data": image.tobytes().hex(),
            }
        )
    return spec


def _write_with_debian(path: Path, tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(_spec()), encoding="utf-8")
    subprocess.run(
        [str(SYSTEM_PYTHON), str(TOOL), "write", str(path), str(spec_path)],
        check=True,
        capture_output=True,
        timeout=60,
    )


def _write_with_lcfusion(path: Path) -> None:
    image = scene_image()
    with BagWriter(path) as writer:
        writer.write_transforms([LASER_TO_CAMERA.inverse()], T0, static=True)
        for k in range(N):
            t = T0 + 0.1 * k
            writer.write_camera_info(CAMERA, t)  # D = []: Debian's has five zeros, same model
            writer.write_scan(scene_scan(t))
            writer.write_image(image, t + 0.01)


def _contents(path: Path) -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    with BagReader(path) as reader:
        for message in reader.messages():
            msg = message.decode()
            if message.topic == "/scan":
                scan = scan_from_msg(msg)
                # genpy truncates stamps to the nanosecond below, BagWriter rounds: 1 ns apart.
                stamp = round(scan.stamp_s, 6)
                out.append(("scan", (stamp, scan.frame_id, scan.ranges_m.tolist())))
            elif message.topic == "/camera/image_raw":
                out.append(("image", image_from_msg(msg).tobytes()))
            elif message.topic == "/camera/camera_info":
                camera = camera_from_msg(msg)
                out.append(("camera", (camera.K.tolist(), camera.width_px, camera.frame_id)))
            else:
                (edge,) = transforms_from_msg(msg)
                matrix = np.round(edge.child_to_parent.as_matrix(), 9).tolist()
                out.append(("tf", (edge.parent, edge.child, matrix)))
    return out


def test_bag_written_by_debian_rosbag_reads_identically(tmp_path: Path) -> None:
    debian, ours = tmp_path / "debian.bag", tmp_path / "ours.bag"
    _write_with_debian(debian, tmp_path)
    _write_with_lcfusion(ours)
    assert _contents(debian) == _contents(ours)


def test_detect_bag_gives_the_same_records_on_both_bags(tmp_path: Path) -> None:
    def carton(_: UInt8Image) -> Prediction:
        return Prediction((("carton", 0.8), ("crate", 0.2)))

    records = []
    for name in ("debian", "ours"):
        bag = tmp_path / f"{name}.bag"
        if name == "debian":
            _write_with_debian(bag, tmp_path)
        else:
            _write_with_lcfusion(bag)
        out = tmp_path / f"out_{name}"
        detect_bag(
            bag,
            BagRunOptions(out_dir=out, write_frames=False),
            classifier=FakeClassifier(carton),
        )
        lines = [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]
        for line in lines:
            line.pop("timing_ms")
            line["stamp"] = round(line["stamp"], 6)
            line["image_stamp"] = round(line["image_stamp"], 6)
        records.append(lines)
    assert len(records[0]) == N
    assert records[0] == records[1]
    assert all(line["detections"] for line in records[0])


def test_bag_written_by_lcfusion_reads_in_debian_rosbag(tmp_path: Path) -> None:
    ours = tmp_path / "ours.bag"
    _write_with_lcfusion(ours)
    result = subprocess.run(
        [str(SYSTEM_PYTHON), str(TOOL), "read", str(ours)],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    types = [row["type"] for row in rows]
    assert types.count("sensor_msgs/LaserScan") == N
    assert types.count("sensor_msgs/Image") == N
    assert types.count("sensor_msgs/CameraInfo") == N
    assert types.count("tf2_msgs/TFMessage") == 1
    scans = [row for row in rows if row["type"] == "sensor_msgs/LaserScan"]
    expected = scene_scan(T0).ranges_m.astype(np.float32)
    np.testing.assert_array_equal(np.asarray(scans[0]["ranges"], np.float32), expected)
    assert [row["stamp"] for row in scans] == pytest.approx([T0, T0 + 0.1, T0 + 0.2])
    image_row = next(row for row in rows if row["type"] == "sensor_msgs/Image")
    assert bytes.fromhex(image_row["data"]) == scene_image().tobytes()
    tf_row = next(row for row in rows if row["type"] == "tf2_msgs/TFMessage")
    assert (tf_row["parent"], tf_row["child"]) == ("laser", "camera_optical")
    np.testing.assert_allclose(
        tf_row["translation"], LASER_TO_CAMERA.inverse().translation_m, atol=1e-12
    )


_CONNECTIONS = """
import sys, rosbag
with rosbag.Bag(sys.argv[1]) as bag:
    latching = {c.topic: c.header.get("latching", b"0").decode() for c in bag._get_connections()}
    times = [t.to_nsec() for _, _, t in bag.read_messages()]
    static = [len(m.transforms) for _, m, _ in bag.read_messages(topics=["/tf_static"])]
print(latching["/tf_static"], latching["/scan"], min(times), len(times), static)
"""


def test_a_recording_from_time_zero_replays_with_tf_static_latched_in_one_message(
    tmp_path: Path,
) -> None:
    from lcfusion.adapters.rosbag.recorder import FrameBagRecorder
    from lcfusion.core.frames import SensorFrame
    from lcfusion.core.types import Transform3D

    path = tmp_path / "sim.bag"
    laser_on_base = Transform3D(np.eye(3), np.array([0.1, 0.0, 0.3]), "laser", "base_link")
    recorder = FrameBagRecorder(path, [laser_on_base, LASER_TO_CAMERA.inverse()])
    for k in range(3):  # a simulation's clock starts at 0
        recorder.write(SensorFrame(0.1 * k, scene_scan(0.1 * k)))
    recorder.close()
    result = subprocess.run(
        [str(SYSTEM_PYTHON), "-c", _CONNECTIONS, str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    tf_static, scan, first_ns, count, static = result.stdout.split(maxsplit=4)
    assert (tf_static, scan) == ("1", "0")  # rosbag play publishes /tf_static latched
    assert int(first_ns) >= 1  # rosbag play drops index entries at time 0
    assert int(count) == 4
    # Latched, only the last /tf_static message reaches a late subscriber: all edges in one.
    assert static.strip() == "[2]"
    info = subprocess.run(
        ["rosbag", "info", str(path)], capture_output=True, text=True, timeout=60, check=True
    )
    assert "invalid" not in info.stdout + info.stderr
