"""The live detection node under stress: late drivers, floods, bad messages, a master restart.

Each test runs the node process of ``node_under_test.py`` (the real node, the fake red
classifier) against the sensor world of ``world.py`` on a real ``rosmaster``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from ros_helpers import (
    NODE_SCRIPT,
    WORLD_SCRIPT,
    Process,
    TopicRecorder,
    free_port,
    start_process,
    wait_until,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

Spawn = Callable[[str, list[str]], Process]
Record = Callable[[str, Any], TopicRecorder]
NODE = "/lcfusion_under_test"
#: Nearest surface of the world's 0.15 m cylinder at (2.0, 0.5): |c| − r, metres.
DISTANCE_M = math.hypot(2.0, 0.5) - 0.15
OBJECT = ["--object", "2.0", "0.5", "0.15"]
LISTENER = Path(__file__).resolve().parent / "listener.py"


def _string_msg() -> Any:
    return __import__("std_msgs.msg", fromlist=["String"]).String


def _records(recorder: TopicRecorder, since: int = 0) -> list[dict[str, Any]]:
    return [json.loads(msg.data) for _, msg in recorder.snapshot()[since:]]


def _assert_the_object(record: dict[str, Any]) -> None:
    [detection] = record["detections"]
    assert detection["label"] == "espresso"
    assert detection["distance_m"] == pytest.approx(DISTANCE_M, abs=0.01)


def _end(node: Process) -> dict[str, Any]:
    """SIGTERM the node; its exit status must be 0; its summary line."""
    os.kill(node.popen.pid, signal.SIGTERM)
    assert node.popen.wait(timeout=15.0) == 0, node.output()
    summary: dict[str, Any] = json.loads(node.output().strip().splitlines()[-1])
    return summary


def test_the_node_waits_for_late_camera_info_and_tf_warning_then_detects(
    rospy_node: Any, spawn: Spawn, record: Record
) -> None:
    detections = record(f"{NODE}/detections", _string_msg())
    world = spawn("world", [str(WORLD_SCRIPT), *OBJECT, "--hold", "camera_info", "tf"])
    node = spawn("node", [str(NODE_SCRIPT), "detect", "_ros/wait_warn_s:=0.5"])
    waiting_camera = "still waiting for camera_info on /camera/camera_info"
    wait_until(lambda: node.output().count(waiting_camera) >= 3, 30.0, "camera_info warnings")
    world.send("start camera_info")
    waiting_tf = "still waiting for TF transform from 'laser' to 'camera'"
    wait_until(lambda: waiting_tf in node.output() or not node.alive(), 30.0, "a TF warning")
    assert node.alive(), node.output()
    assert detections.count() == 0
    world.send("start tf")
    wait_until(lambda: detections.count() >= 3 or not node.alive(), 30.0, "3 detection records")
    for record_ in _records(detections):
        _assert_the_object(record_)
    assert _end(node)["frames"] >= 3


def test_a_stopped_node_ends_cleanly_while_still_waiting_for_tf(
    rospy_node: Any, spawn: Spawn
) -> None:
    spawn("world", [str(WORLD_SCRIPT), *OBJECT, "--hold", "tf"])
    node = spawn("node", [str(NODE_SCRIPT), "detect", "_ros/wait_warn_s:=0.2"])
    wait_until(lambda: "still waiting for TF" in node.output(), 30.0, "a TF warning")
    started = time.monotonic()
    assert _end(node)["frames"] == 0
    assert time.monotonic() - started < 5.0


def test_a_give_up_timeout_still_ends_the_node_with_a_clear_error(
    rospy_node: Any, spawn: Spawn
) -> None:
    spawn("world", [str(WORLD_SCRIPT), *OBJECT, "--hold", "tf"])
    node = spawn("node", [str(NODE_SCRIPT), "detect", "_ros/wait_timeout_s:=1.0"])
    assert node.popen.wait(timeout=30.0) != 0
    assert "no TF transform from 'laser' to 'camera' within 1 s" in node.output()


def test_the_node_keeps_detecting_through_floods_bad_messages_and_a_camera_change(
    rospy_node: Any, spawn: Spawn, record: Record
) -> None:
    detections = record(f"{NODE}/detections", _string_msg())
    # Scans at 300 Hz: ten times the world's usual 30 Hz (images stay at 10 Hz).
    world = spawn("world", [str(WORLD_SCRIPT), *OBJECT, "--scan-rate", "300"])
    node = spawn("node", [str(NODE_SCRIPT), "detect"])
    wait_until(lambda: detections.count() >= 5 or not node.alive(), 30.0, "5 records")
    world.send("garble")  # from now on every tick also sends bad and out-of-order messages
    before_change = detections.count()
    wait_until(lambda: detections.count() >= before_change + 5, 30.0, "records while garbled")
    narrow_box = _records(detections)[-1]["detections"][0]["box_xyxy"]
    world.send("camera wide")
    changed = detections.count()
    wait_until(lambda: detections.count() >= changed + 10, 30.0, "records after the change")
    assert node.alive(), node.output()
    records = _records(detections)
    for record_ in records:
        _assert_the_object(record_)
    # The box follows the new focal length (180 px against 250 px): the detector was rebuilt.
    wide_box = records[-1]["detections"][0]["box_xyxy"]
    assert wide_box[2] - wide_box[0] < 0.85 * (narrow_box[2] - narrow_box[0])
    stamps = [r["stamp"] for r in records]
    assert stamps == sorted(stamps)
    summary = _end(node)
    assert summary["errors"]["ScanError"] >= 1
    assert summary["errors"]["ImageError"] >= 2
    assert summary["sync"]["scans_dropped"]["late"] >= 1
    assert summary["frames"] >= len(records)
    assert "dropped /scan" in node.output() or "dropped /camera/image_raw" in node.output()


@pytest.fixture
def own_master(ros_master: Any, tmp_path: Path) -> Iterator[Callable[[], subprocess.Popen[bytes]]]:
    """A rosmaster of this test's own (``start()`` (re)starts it on the same port); the
    session's master only makes the test skip where ROS is not installed."""
    port = free_port()
    env = dict(ros_master.env)
    env["ROS_MASTER_URI"] = f"http://127.0.0.1:{port}"
    masters: list[subprocess.Popen[bytes]] = []

    def start() -> subprocess.Popen[bytes]:
        rosgraph = __import__("rosgraph")
        out = (tmp_path / f"master{len(masters)}.log").open("wb")
        master = subprocess.Popen(
            ["rosmaster", "--core", "-p", str(port)], env=env, stdout=out, stderr=out
        )
        masters.append(master)
        wait_until(lambda: rosgraph.is_master_online(env["ROS_MASTER_URI"]), 15.0, "rosmaster")
        return master

    start.env = env  # type: ignore[attr-defined]
    yield start
    for master in masters:
        if master.poll() is None:
            master.kill()
            master.wait()


def _spawn_with(env: dict[str, str], tmp_path: Path, name: str, argv: list[str]) -> Process:
    return start_process(name, argv, env, tmp_path)


def _heard(listener: Process) -> int:
    return sum(1 for line in listener.output().splitlines() if line.startswith("{"))


def test_the_node_survives_a_master_restart_and_registers_again(
    own_master: Any, tmp_path: Path
) -> None:
    master = own_master()
    env = own_master.env
    processes = [
        _spawn_with(env, tmp_path, "world", [str(WORLD_SCRIPT), *OBJECT]),
        _spawn_with(env, tmp_path, "node", [str(NODE_SCRIPT), "detect"]),
        _spawn_with(env, tmp_path, "before", [str(LISTENER), f"{NODE}/detections"]),
    ]
    world, node, before = processes
    try:
        wait_until(lambda: _heard(before) >= 5, 60.0, "5 records before the restart")
        master.kill()
        master.wait()
        heard = _heard(before)
        # Connections between nodes outlive the master: detections keep flowing.
        wait_until(lambda: _heard(before) >= heard + 5, 30.0, "records without a master")
        own_master()
        after = _spawn_with(env, tmp_path, "after", [str(LISTENER), f"{NODE}/detections"])
        processes.append(after)
        # A subscriber that came after the restart finds the node: it registered again.
        wait_until(lambda: _heard(after) >= 5, 60.0, "records to a new subscriber")
        assert node.alive(), node.output()
        for line in after.output().splitlines():
            if line.startswith("{"):
                _assert_the_object(json.loads(line))
        os.kill(node.popen.pid, signal.SIGTERM)
        assert node.popen.wait(timeout=15.0) == 0, node.output()
        assert world.alive()
    finally:
        for process in processes:
            if process.popen.poll() is None:
                process.popen.kill()
                process.popen.wait()
