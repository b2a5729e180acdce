"""Fixtures for the live ROS 1 tests: a real ``rosmaster`` on a free port and a test node.

Every test here is skipped, with the command that enables it, when ROS 1 is not installed.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from lcfusion.adapters.ros1 import INSTALL_HINT, import_rospy, ros_available

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
WORLD_SCRIPT = HERE / "world.py"
NODE_SCRIPT = HERE / "node_under_test.py"


def wait_until(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``condition`` every 10 ms until it holds; fail naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.01)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@dataclass
class RosMaster:
    """A running ``rosmaster --core``: its URI, its process and the environment to reach it."""

    uri: str
    process: subprocess.Popen[bytes]
    env: dict[str, str]
    log_dir: Path


@pytest.fixture(scope="session")
def ros_master(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RosMaster]:
    """A real ROS master for the whole session, ended by its pid at teardown."""
    if not ros_available() or shutil.which("rosmaster") is None:
        pytest.skip(f"ROS 1 (rospy, rosmaster) is not installed: {INSTALL_HINT}")
    port = _free_port()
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


@dataclass
class TopicRecorder:
    """Records every message on a topic with its arrival time (``time.time()``)."""

    messages: list[tuple[float, Any]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, msg: Any) -> None:
        with self.lock:
            self.messages.append((time.time(), msg))

    def snapshot(self) -> list[tuple[float, Any]]:
        """A copy of the messages so far."""
        with self.lock:
            return list(self.messages)

    def count(self) -> int:
        """How many messages arrived so far."""
        with self.lock:
            return len(self.messages)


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


@dataclass
class Process:
    """A helper process of a test (the sensor world or the node under test)."""

    name: str
    popen: subprocess.Popen[str]
    log: Path

    def send(self, line: str) -> None:
        """Write one command line to the process' stdin."""
        assert self.popen.stdin is not None
        self.popen.stdin.write(line + "\n")
        self.popen.stdin.flush()

    def output(self) -> str:
        """Everything the process printed so far."""
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.popen.poll() is None


@pytest.fixture
def spawn(ros_master: RosMaster, tmp_path: Path) -> Iterator[Callable[[str, list[str]], Process]]:
    """Start helper processes (``spawn(name, argv)``); each is ended by its pid at teardown."""
    processes: list[Process] = []

    def start(name: str, argv: list[str]) -> Process:
        log = tmp_path / f"{name}.log"
        env = dict(ros_master.env)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
        env["PYTHONUNBUFFERED"] = "1"
        with log.open("w") as out:
            popen = subprocess.Popen(
                [sys.executable, *argv],
                env=env,
                stdin=subprocess.PIPE,
                stdout=out,
                stderr=subprocess.STDOUT,
                text=True,
                cwd=REPO,
            )
        process = Process(name, popen, log)
        processes.append(process)
        return process

    yield start
    for process in reversed(processes):
        if process.popen.poll() is None:
            os.kill(process.popen.pid, 9)
            process.popen.wait()
