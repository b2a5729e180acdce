"""Writes and reads bags with Debian's real ROS 1 ``rosbag`` (run with /usr/bin/python3).

Not a test module: ``tests/adapters/test_rosbag_debian.py`` runs it in a subprocess with the
system interpreter, which has ``rosbag`` and the message packages but not numpy.

    python3 debian_rosbag_tool.py write OUT.bag SPEC.json   # messages described in SPEC
    python3 debian_rosbag_tool.py read IN.bag                # one JSON line per message

SPEC is a JSON list of ``{"kind": "scan" | "image" | "camera_info" | "tf_static", ...}``
objects with the fields of the ROS message (``data`` of an image in hex).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import genpy
import rosbag
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import CameraInfo, Image, LaserScan
from tf2_msgs.msg import TFMessage


def _header(msg: object, item: dict[str, object]) -> None:
    msg.header.stamp = genpy.Time.from_sec(item["stamp"])  # type: ignore[attr-defined]
    msg.header.frame_id = item["frame_id"]  # type: ignore[attr-defined]


def write(path: str, spec_path: str) -> None:
    spec = json.loads(Path(spec_path).read_text(encoding="utf-8"))
    with rosbag.Bag(path, "w") as bag:
        for item in spec:
            kind = item["kind"]
            if kind == "scan":
                msg = LaserScan()
                _header(msg, item)
                for name in ("angle_min", "angle_max", "angle_increment", "range_min", "range_max"):
                    setattr(msg, name, item[name])
                msg.ranges = item["ranges"]
                topic = "/scan"
            elif kind == "image":
                msg = Image()
                _header(msg, item)
                msg.height, msg.width = item["height"], item["width"]
                msg.encoding, msg.step = item["encoding"], item["step"]
                msg.data = bytes.fromhex(item["data"])
                topic = "/camera/image_raw"
            elif kind == "camera_info":
                msg = CameraInfo()
                _header(msg, item)
                msg.height, msg.width = item["height"], item["width"]
                msg.distortion_model = item["distortion_model"]
                msg.D, msg.K = item["D"], item["K"]
                msg.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
                k = item["K"]
                msg.P = [*k[:3], 0.0, *k[3:6], 0.0, *k[6:], 0.0]
                topic = "/camera/camera_info"
            else:
                edge = TransformStamped()
                _header(edge, item)
                edge.child_frame_id = item["child_frame_id"]
                t, q = edge.transform.translation, edge.transform.rotation
                t.x, t.y, t.z = item["translation"]
                q.x, q.y, q.z, q.w = item["rotation"]
                msg = TFMessage(transforms=[edge])
                topic = "/tf_static"
            bag.write(topic, msg, genpy.Time.from_sec(item["stamp"]))


def read(path: str) -> None:
    with rosbag.Bag(path) as bag:
        for topic, msg, stamp in bag.read_messages():
            record: dict[str, object] = {"topic": topic, "type": msg._type, "t": stamp.to_sec()}
            if msg._type == "sensor_msgs/LaserScan":
                record.update(
                    stamp=msg.header.stamp.to_sec(),
                    frame_id=msg.header.frame_id,
                    ranges=list(msg.ranges),
                    angle_min=msg.angle_min,
                    angle_increment=msg.angle_increment,
                )
            elif msg._type == "sensor_msgs/Image":
                record.update(
                    stamp=msg.header.stamp.to_sec(),
                    encoding=msg.encoding,
                    width=msg.width,
                    height=msg.height,
                    step=msg.step,
                    data=bytes(msg.data).hex(),
                )
            elif msg._type == "sensor_msgs/CameraInfo":
                record.update(
                    K=list(msg.K),
                    D=list(msg.D),
                    width=msg.width,
                    height=msg.height,
                    frame_id=msg.header.frame_id,
                )
            elif msg._type == "tf2_msgs/TFMessage":
                edge = msg.transforms[0]
                t, q = edge.transform.translation, edge.transform.rotation
                record.update(
                    parent=edge.header.frame_id,
                    child=edge.child_frame_id,
                    translation=[t.x, t.y, t.z],
                    rotation=[q.x, q.y, q.z, q.w],
                )
            print(json.dumps(record))


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], sys.argv[3])
    else:
        read(sys.argv[2])
