"""Mission mode live: the node drives a simulated robot over real topics of a real master.

The sensor world integrates the node's ``/RosAria/cmd_vel`` (a unicycle) and publishes the
resulting odometry and scans, so the node closes the loop through ROS exactly as on a robot.
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from ros_helpers import NODE_SCRIPT, WORLD_SCRIPT, Process, TopicRecorder, wait_until

pytestmark = pytest.mark.ros

Spawn = Callable[[str, list[str]], Process]
Record = Callable[[str, Any], TopicRecorder]
#: Mission parameters as private ROS params (``_name:=yaml``), as a launch file would set them.
NAVIGATION = (
    "_navigation:={interest: {labels: [espresso], dwell_s: 1.0}, timeout_s: 40.0,"
    " controller: {limits: {max_linear_accel_mps2: 1.0}}, out_dir: '%s'}"
)
WATCHDOG_S = 0.5  # the controller's default scan and odometry timeouts


def _geometry() -> Any:
    return __import__("geometry_msgs.msg", fromlist=["Twist"])


def _commands(recorder: TopicRecorder) -> list[tuple[float, float, float]]:
    return [(t, m.linear.x, m.angular.z) for t, m in recorder.snapshot()]


def _moving(recorder: TopicRecorder) -> bool:
    return any(v > 0.05 for _, v, _ in _commands(recorder))


def _navigate(
    spawn: Spawn, goal: tuple[float, float, float], *world: str, out_dir: Path | str = ""
) -> Process:
    spawn("world", [str(WORLD_SCRIPT), "--simulate", *world])
    return spawn("node", [str(NODE_SCRIPT), "navigate", *map(str, goal), NAVIGATION % out_dir])


@pytest.mark.slow
def test_mission_drives_to_the_goal_and_dwells_at_the_object_of_interest(
    rospy_node: Any, spawn: Spawn, record: Record, tmp_path: Path
) -> None:
    nav_msgs = __import__("nav_msgs.msg", fromlist=["Odometry"])
    commands = record("/RosAria/cmd_vel", _geometry().Twist)
    odometry = record("/RosAria/pose", nav_msgs.Odometry)
    # Starting 0.4 rad left of the goal's direction, with the object ahead on the left.
    node = _navigate(
        spawn,
        (3.0, 0.0, 0.0),
        *("--start", "0", "0", "0.4", "--object", "1.6", "0.6", "0.12"),
        out_dir=tmp_path / "mission",
    )
    node.popen.wait(timeout=50.0)
    assert node.popen.returncode == 0, node.output()
    summary = json.loads(node.output().strip().splitlines()[-1])
    assert summary["end_reason"] == "goal_reached"
    [[label, t_start, t_end]] = summary["stops"]
    assert label == "espresso"
    assert t_end - t_start >= 1.0
    sent = _commands(commands)
    # Steers toward the goal: it turns right (clockwise) and drives forward before the stop ...
    first_moves = [(v, w) for _, v, w in sent if v > 0.0][:5]
    assert first_moves
    assert all(w < 0.0 for _, w in first_moves)
    assert any(v > 0.05 for t, v, _ in sent if t < t_start)
    # ... holds still for the whole dwell ...
    during = [(v, w) for t, v, w in sent if t_start + 0.05 < t < t_end - 0.05]
    assert during
    assert set(during) == {(0.0, 0.0)}
    # ... moves on afterwards, and ends at the goal with zero velocity.
    assert any(v > 0.05 for t, v, _ in sent if t > t_end)
    assert sent[-1][1:] == (0.0, 0.0)
    _, last = odometry.snapshot()[-1]
    position = last.pose.pose.position
    assert math.hypot(position.x - 3.0, position.y) < 0.2
    # The stop's capture and the trajectory log were written.
    assert (tmp_path / "mission" / "stop_0.png").stat().st_size > 1000
    header = (tmp_path / "mission" / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t_s,x_m,y_m,theta_rad,v_mps,omega_radps,mode"


def _expect_zero_after(world: Process, commands: TopicRecorder, stream: str) -> None:
    """Stop ``stream`` in the world: within the watchdog time the robot's last motion command
    is sent, and only zeros follow.

    A zero may also come *before* the last motion command: the base's own watchdog zeroes a
    loop that stalls for 0.5 s (a loaded host), and the loop may then still act on a scan the
    world published just before the stop. So the check is on the last motion command, not on
    the first zero.
    """
    world.send(f"stop {stream}")
    stopped_at = time.time()

    def zeros() -> list[float]:
        return [t for t, v, w in _commands(commands) if t > stopped_at and (v, w) == (0, 0)]

    def since_last_motion() -> tuple[float, list[tuple[float, float]]]:
        after = [(t, v, w) for t, v, w in _commands(commands) if t > stopped_at]
        last = max((t for t, v, w in after if (v, w) != (0, 0)), default=stopped_at)
        return last, [(v, w) for t, v, w in after if t > last]

    wait_until(lambda: bool(zeros()), 5.0, f"a zero-velocity command after stopping {stream}")
    wait_until(
        lambda: len(since_last_motion()[1]) >= 3, 5.0, "three commands after the last motion"
    )
    last_motion, settled = since_last_motion()
    # The watchdog (0.5 s) plus one read timeout and one control period of slack.
    assert last_motion - stopped_at < WATCHDOG_S + 0.4
    assert len(settled) >= 3
    assert set(settled) == {(0.0, 0.0)}


def _resume(world: Process, commands: TopicRecorder, stream: str) -> None:
    world.send(f"start {stream}")
    resumed_at = time.time()
    wait_until(
        lambda: any(t > resumed_at and v > 0.05 for t, v, _ in _commands(commands)),
        10.0,
        f"the robot to drive again after {stream} resumed",
    )


@pytest.mark.slow
def test_watchdog_stops_on_stale_scans_or_odometry_and_sigint_leaves_zero_last(
    rospy_node: Any, spawn: Spawn, record: Record
) -> None:
    commands = record("/RosAria/cmd_vel", _geometry().Twist)
    world = spawn("world", [str(WORLD_SCRIPT), "--simulate"])
    node = spawn("node", [str(NODE_SCRIPT), "navigate", "20.0", "0.0", "0.0", NAVIGATION % ""])
    wait_until(lambda: _moving(commands) or not node.alive(), 30.0, "the robot to drive")
    assert node.alive(), node.output()

    _expect_zero_after(world, commands, "scan")
    # Fresh scans release the watchdog; then stale odometry stops the robot as well.
    _resume(world, commands, "scan")
    _expect_zero_after(world, commands, "odom")
    # Fresh odometry releases it again; SIGINT while driving ends on zero velocity.
    _resume(world, commands, "odom")
    os.kill(node.popen.pid, signal.SIGINT)
    assert node.popen.wait(timeout=10.0) == 0, node.output()
    sent = _commands(commands)
    assert sent[-1][1:] == (0.0, 0.0)
    assert json.loads(node.output().strip().splitlines()[-1])["end_reason"] == "source_ended"
