"""Helpers of the live ROS 1 tests (paths, polling, recorded topics, helper processes)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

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


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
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


def start_process(name: str, argv: list[str], env: dict[str, str], log_dir: Path) -> Process:
    """Start ``python ARGV`` from the repository with ``env`` (the repository on its path),
    its stdin a pipe and its output in ``log_dir/<name>.log``."""
    log = log_dir / f"{name}.log"
    env = dict(env)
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
    return Process(name, popen, log)
