"""Fixtures for the live ROS 1 tests: a real ``rosmaster`` on a free port and a test node.

Every test here is skipped, with the command that enables it, when ROS 1 is not installed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from ros_helpers import Process, RosMaster, TopicRecorder, free_port, start_process

from lcfusion.adapters.ros import INSTALL_HINT, import_rospy, ros_available


@pytest.fixture(scope="session")
def ros_master(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RosMaster]:
    """A real ROS master for the whole session, ended by its pid at teardown."""
    if not ros_available() or shutil.which("rosmaster") is None:
        pytest.skip(f"ROS 1 (rospy, rosmaster) is not installed: {INSTALL_HINT}")
    port = free_port()
    log_dir = tmp_path_factory.mktemp("ros_log")
    uri = f"http://127.0.0.1:{port}"
    overrides = {
        "ROS_MASTER_URI": uri,
        "ROS_LOG_DIR": str(log_dir),
        "ROS_HOME": str(log_dir),
        "ROS_IP": "127.0.0.1",
    }
    saved = {key: os.environ.get(key) for key in overrides}
    os.environ.update(overrides)
    env = dict(os.environ)
    with (log_dir / "rosmaster.out").open("wb") as out:
        process = subprocess.Popen(
            ["rosmaster", "--core", "-p", str(port)], env=env, stdout=out, stderr=subprocess.STDOUT
        )
    rosgraph = __import__("rosgraph")
    try:
        deadline = time.monotonic() + 15.0
        while not rosgraph.is_master_online(uri):
            if process.poll() is not None or time.monotonic() > deadline:
                log = (log_dir / "rosmaster.out").read_text(errors="replace")
                pytest.fail(f"rosmaster on port {port} did not come up: {log}")
            time.sleep(0.05)
        yield RosMaster(uri, process, env, log_dir)
    finally:
        os.kill(process.pid, 15)
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            os.kill(process.pid, 9)
            process.wait()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture(scope="session")
def rospy_node(ros_master: RosMaster) -> Iterator[Any]:
    """This test process registered as a ROS node; yields the ``rospy`` module."""
    rospy = import_rospy()
    rospy.init_node("lcfusion_test", anonymous=True, disable_signals=True)
    yield rospy
    rospy.signal_shutdown("tests finished")


@pytest.fixture
def record(rospy_node: Any) -> Iterator[Callable[[str, Any], TopicRecorder]]:
    """Subscribe to topics for one test: ``record(topic, msg_class) -> TopicRecorder``."""
    subscribers: list[Any] = []

    def subscribe(topic: str, msg_class: Any) -> TopicRecorder:
        recorder = TopicRecorder()
        subscribers.append(rospy_node.Subscriber(topic, msg_class, recorder, queue_size=1000))
        return recorder

    yield subscribe
    for subscriber in subscribers:
        subscriber.unregister()


@pytest.fixture
def spawn(ros_master: RosMaster, tmp_path: Path) -> Iterator[Callable[[str, list[str]], Process]]:
    """Start helper processes (``spawn(name, argv)``); each is ended by its pid at teardown."""
    processes: list[Process] = []

    def start(name: str, argv: list[str]) -> Process:
        process = start_process(name, argv, ros_master.env, tmp_path)
        processes.append(process)
        return process

    yield start
    for process in reversed(processes):
        if process.popen.poll() is None:
            os.kill(process.popen.pid, 9)
            process.popen.wait()
