"""The wait for a node's first camera_info / TF transform (pure: no ROS needed)."""

from __future__ import annotations

import time

import pytest

from lcfusion.adapters.ros.waiting import WaitPolicy, wait_for
from lcfusion.errors import RosError


class _Arrives:
    """A resource that appears ``after_s`` seconds after the first poll."""

    def __init__(self, after_s: float) -> None:
        self.after_s = after_s
        self.start: float | None = None
        self.polls = 0

    def __call__(self, seconds: float) -> str | None:
        self.polls += 1
        now = time.monotonic()
        if self.start is None:
            self.start = now
        if now - self.start >= self.after_s:
            return "camera"
        time.sleep(seconds)
        return None


def test_waits_past_the_warning_interval_warning_each_time_until_it_comes() -> None:
    warnings: list[str] = []
    policy = WaitPolicy(timeout_s=0.0, warn_every_s=0.1, poll_s=0.02)
    found = wait_for(_Arrives(0.35), "camera_info on /cam", policy, lambda: False, warnings.append)
    assert found == "camera"
    assert 2 <= len(warnings) <= 4
    assert warnings[0] == "still waiting for camera_info on /cam (0 s)"


def test_gives_up_after_the_timeout_naming_what_is_missing() -> None:
    policy = WaitPolicy(timeout_s=0.2, warn_every_s=10.0, poll_s=0.05)
    started = time.monotonic()
    with pytest.raises(RosError, match=r"^no TF transform from 'laser' to 'cam' within 0.2 s$"):
        wait_for(_Arrives(5.0), "TF transform from 'laser' to 'cam'", policy, lambda: False, print)
    assert 0.2 <= time.monotonic() - started < 1.0


def test_a_stop_ends_the_wait_within_one_poll() -> None:
    stop_at = time.monotonic() + 0.15
    policy = WaitPolicy(timeout_s=0.0, warn_every_s=10.0, poll_s=0.05)
    found = wait_for(_Arrives(60.0), "x", policy, lambda: time.monotonic() > stop_at, print)
    assert found is None
    assert time.monotonic() - stop_at < 0.2


def test_a_resource_already_there_is_returned_without_a_warning() -> None:
    warnings: list[str] = []
    found = wait_for(_Arrives(0.0), "x", WaitPolicy(), lambda: False, warnings.append)
    assert (found, warnings) == ("camera", [])
