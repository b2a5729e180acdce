"""``lcfusion ros detect`` as a user runs it: the real CLI, the real offline model, roslaunch."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
from collections.abc import Callable
from typing import Any

import pytest
from ros_helpers import REPO, WORLD_SCRIPT, Process, TopicRecorder, wait_until

from lcfusion.app.cli import main

pytestmark = pytest.mark.ros

Spawn = Callable[[str, list[str]], Process]
Record = Callable[[str, Any], TopicRecorder]
LAUNCH = REPO / "examples" / "ros" / "lcfusion_ros" / "launch" / "detect.launch"


@pytest.mark.slow
@pytest.mark.torch
def test_cli_node_detects_the_coffee_poster_as_espresso_at_its_distance(
    rospy_node: Any, spawn: Spawn, record: Record
) -> None:
    std_msgs = __import__("std_msgs.msg", fromlist=["String"])
    detections = record("/lcfusion/detections", std_msgs.String)
    spawn("world", [str(WORLD_SCRIPT), "--scene", "coffee"])
    node = spawn("node", ["-m", "lcfusion", "ros", "detect", "--model", "efficientnet_lite0"])
    wait_until(lambda: detections.count() >= 3 or not node.alive(), 90.0, "3 detection records")
    assert node.alive(), node.output()
    os.kill(node.popen.pid, signal.SIGINT)
    assert node.popen.wait(timeout=15.0) == 0, node.output()
    from world import coffee_scene

    truth = coffee_scene().truths[0]
    for _, msg in detections.snapshot():
        [found] = json.loads(msg.data)["detections"]
        assert found["label"] == "espresso"
        assert found["distance_m"] == pytest.approx(truth.nearest_m, abs=0.01)
        assert found["bearing_rad"] == pytest.approx(truth.bearing_rad, abs=math.radians(1.0))
    summary = json.loads(node.output().strip().splitlines()[-1])
    assert summary["frames"] >= 3


def test_cli_without_a_master_fails_with_a_clear_error(
    ros_master: Any, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ROS_MASTER_URI", "http://127.0.0.1:9")
    assert main(["ros", "detect"]) == 2
    assert "error: no ROS master at ROS_MASTER_URI=http://127.0.0.1:9" in capsys.readouterr().err


def test_cli_rejects_arguments_that_are_not_remappings(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["ros", "detect", "oops"]) == 2
    assert "ROS remappings look like NAME:=VALUE" in capsys.readouterr().err


def _roslaunch(env: dict[str, str], *args: str) -> str:
    """The standard output of ``roslaunch ARGS`` (which fails the test if roslaunch fails)."""
    done = subprocess.run(
        ["roslaunch", *args], env=env, capture_output=True, text=True, check=True, timeout=30
    )
    return done.stdout


def test_launch_example_starts_lcfusion_with_its_params(ros_master: Any) -> None:
    env = dict(ros_master.env, ROS_PACKAGE_PATH=str(LAUNCH.parents[2]))
    args = _roslaunch(env, "--args", "/lcfusion", str(LAUNCH))
    assert "lcfusion_node detect --params" in args
    assert "pioneer.yaml --model efficientnet_lite0 __name:=lcfusion" in args
    params = _roslaunch(env, "--dump-params", str(LAUNCH))
    assert "/lcfusion/ros/topics/scan: /scan" in params


def test_navigate_launch_example_passes_the_goal_and_the_speed_limits(ros_master: Any) -> None:
    launch = LAUNCH.with_name("navigate.launch")
    env = dict(ros_master.env, ROS_PACKAGE_PATH=str(LAUNCH.parents[2]))
    args = _roslaunch(env, "--args", "/lcfusion", str(launch), "goal_x:=1.5")
    assert "lcfusion_node navigate --goal 1.5 5.2 0.2618" in args
    params = _roslaunch(env, "--dump-params", str(launch))
    assert "/lcfusion/navigation/controller/limits/max_linear_mps: 0.5" in params
