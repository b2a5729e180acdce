"""The live node end to end: a real master, a sensor world process and the node process."""

from __future__ import annotations

import json
import math
import os
import signal
from collections.abc import Callable
from typing import Any

import pytest
from ros_helpers import NODE_SCRIPT, WORLD_SCRIPT, Process, TopicRecorder, wait_until

pytestmark = pytest.mark.ros

Spawn = Callable[[str, list[str]], Process]
Record = Callable[[str, Any], TopicRecorder]
NODE = "/lcfusion_under_test"


def _msgs(name: str) -> Any:
    return __import__("importlib").import_module(name)


def _stop(process: Process, timeout_s: float = 10.0) -> int:
    """SIGTERM the process (as roslaunch does after SIGINT) and wait for it to exit."""
    os.kill(process.popen.pid, signal.SIGTERM)
    return process.popen.wait(timeout=timeout_s)


@pytest.mark.slow
def test_detect_node_publishes_the_object_label_and_distance(
    rospy_node: Any, spawn: Spawn, record: Record
) -> None:
    std_msgs = _msgs("std_msgs.msg")
    visualization_msgs = _msgs("visualization_msgs.msg")
    detections = record(f"{NODE}/detections", std_msgs.String)
    markers = record(f"{NODE}/markers", visualization_msgs.MarkerArray)
    world = spawn("world", [str(WORLD_SCRIPT), "--object", "2.0", "0.5", "0.15"])
    node = spawn("node", [str(NODE_SCRIPT), "detect"])
    wait_until(lambda: detections.count() >= 8 or not node.alive(), 30.0, "8 detection records")
    assert node.alive(), node.output()
    assert _stop(node) == 0, node.output()
    records = [json.loads(msg.data) for _, msg in detections.snapshot()]
    for rec in records:
        assert rec["image_stamp"] == pytest.approx(rec["stamp"], abs=1e-6)
        [detection] = rec["detections"]
        assert detection["label"] == "espresso"
        # Nearest surface of a 0.15 m cylinder centred at (2.0, 0.5): |c| − r.
        assert detection["distance_m"] == pytest.approx((2.0**2 + 0.5**2) ** 0.5 - 0.15, abs=0.01)
        assert detection["bearing_rad"] == pytest.approx(0.2450, abs=0.01)
        x0, y0, x1, y1 = detection["box_xyxy"]
        assert 0 <= x0 < x1 <= 320
        assert 0 <= y0 < y1 <= 240
        assert detection["proposals"]
        assert rec["latency_ms"] > 0.0
    # Tracked (on by default) in the odometry frame: one track on the cylinder, at rest, whose
    # id every detection carries once the track is confirmed.
    tracked = [rec for rec in records if rec["tracks"]]
    assert len(tracked) >= len(records) - 3
    for rec in tracked:
        [track] = rec["tracks"]
        assert track["frame"] == "odom"
        assert math.hypot(track["position"][0] - 2.0, track["position"][1] - 0.5) < 0.2
        assert math.hypot(*track["velocity"]) < 0.1
        assert rec["detections"][0]["track_id"] == track["id"]
    wait_until(lambda: markers.count() > 0, 5.0, "a MarkerArray")
    texts = [m.text for _, array in markers.snapshot() for m in array.markers]
    assert any(text.startswith(f"#{tracked[0]['tracks'][0]['id']} espresso") for text in texts)
    summary = json.loads(node.output().strip().splitlines()[-1])
    assert summary["frames"] >= len(records)
    assert summary["tracks"] == 1
    assert world.alive()
