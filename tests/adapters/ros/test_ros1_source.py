"""The ROS sensor source against a real master and a sensor world in a second process."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from ros_helpers import WORLD_SCRIPT, Process, wait_until

from lcfusion.adapters.ros import RosSensorSource, lookup_extrinsic
from lcfusion.adapters.ros.waiting import WaitPolicy
from lcfusion.core.frames import SensorFrame
from lcfusion.errors import RosError

pytestmark = pytest.mark.ros

Spawn = Callable[[str, list[str]], Process]


def _read(source: RosSensorSource, n: int, timeout_s: float = 10.0) -> list[SensorFrame]:
    frames: list[SensorFrame] = []
    deadline = time.monotonic() + timeout_s
    while len(frames) < n:
        assert time.monotonic() < deadline, f"only {len(frames)} of {n} frames in {timeout_s} s"
        frame = source.read()
        assert frame is not None
        if not frame.stale:
            frames.append(frame)
    return frames


def _world(spawn: Spawn, *extra: str) -> Process:
    return spawn("world", [str(WORLD_SCRIPT), "--object", "2.0", "0.0", "0.15", *extra])


def _source(image_topic: str | None = "/camera/image_raw", **options: Any) -> RosSensorSource:
    """A source on the world's default topics."""
    return RosSensorSource("/scan", "/RosAria/pose", image_topic, "/camera/camera_info", **options)


@pytest.mark.parametrize("compressed", [False, True], ids=["raw", "compressed"])
def test_pairs_mode_delivers_synchronised_scan_and_image_frames(
    rospy_node: Any, spawn: Spawn, compressed: bool
) -> None:
    image_topic = "/camera/image_raw/compressed" if compressed else "/camera/image_raw"
    source = _source(image_topic, compressed=compressed, mode="pairs")
    world = _world(spawn, *(["--compressed"] if compressed else []))
    try:
        camera = source.wait_for_camera(timeout_s=10.0)
        assert camera is not None
        assert (camera.width_px, camera.height_px) == (320, 240)
        frames = _read(source, 3)
    finally:
        source.close()
    assert world.alive(), world.output()
    for frame in frames:
        assert frame.image is not None
        assert frame.image.shape == (240, 320, 3)
        assert frame.camera is not None
        assert (frame.camera.width_px, frame.camera.height_px) == (320, 240)
        assert frame.arrival_s is not None
        assert frame.arrival_s == pytest.approx(time.time(), abs=10.0)
        assert frame.image_stamp_s == pytest.approx(frame.stamp_s, abs=1e-6)
        assert float(np.nanmin(frame.scan.ranges_m)) == pytest.approx(1.85, abs=1e-3)
        assert frame.pose is not None
        # The red band of the cylinder straight ahead is centred on the principal point.
        red_columns = np.flatnonzero(frame.image[120, :, 0] == 200)
        assert red_columns.mean() == pytest.approx(160.0, abs=2.0)
    stamps = [f.stamp_s for f in frames]
    assert stamps == sorted(stamps)
    assert source.sync_report.pairs >= 3


def test_scans_mode_delivers_every_scan_and_goes_stale_when_scans_stop(
    rospy_node: Any, spawn: Spawn
) -> None:
    source = _source(frame_timeout_s=0.05, mode="scans")
    world = _world(spawn)
    try:
        frames = _read(source, 30)
        gaps = np.diff([f.stamp_s for f in frames])
        assert np.median(gaps) == pytest.approx(1 / 30, abs=0.01)
        wait_until(lambda: _has_pair(source), 5.0, "a scan frame carrying a synchronised pair")
        world.send("stop scan")
        wait_until(lambda: _is_stale(source), 5.0, "a stale frame")
    finally:
        source.close()
    assert source.read() is None


def _is_stale(source: RosSensorSource) -> bool:
    frame = source.read()
    assert frame is not None
    if not frame.stale:
        return False
    assert frame.paired is None
    assert frame.image is None
    return True


def _has_pair(source: RosSensorSource) -> bool:
    frame = source.read()
    assert frame is not None
    pair = frame.paired
    if pair is None:
        return False
    assert frame.image is None  # the scan-rate frame itself carries no image
    assert pair.image is not None
    assert pair.camera is not None
    assert pair.image_stamp_s == pytest.approx(pair.stamp_s, abs=1e-6)
    return True


def test_extrinsic_from_tf_is_the_world_laser_to_camera_transform(
    rospy_node: Any, spawn: Spawn
) -> None:
    _world(spawn)
    extrinsic = lookup_extrinsic("laser", "camera", WaitPolicy(timeout_s=10.0))
    assert extrinsic is not None
    # A point 2 m ahead of the laser is 2 m along the optical axis, 0.3 m below it.
    np.testing.assert_allclose(
        extrinsic.laser_to_camera.apply(np.array([[2.0, 0.0, 0.0]])), [[0.0, 0.3, 2.0]], atol=1e-9
    )


def test_waiting_for_camera_info_times_out_or_ends_on_stop(rospy_node: Any) -> None:
    source = RosSensorSource("/scan", "/RosAria/pose", "/camera/image_raw", "/nobody/camera_info")
    try:
        with pytest.raises(RosError, match=r"no camera_info on /nobody/camera_info within 0.2 s"):
            source.wait_for_camera(timeout_s=0.2)
        source.request_stop()
        started = time.monotonic()
        assert source.wait_for_camera(timeout_s=10.0) is None
        assert time.monotonic() - started < 1.0
        assert source.read() is None
    finally:
        source.close()


def test_a_late_tf_transform_is_waited_for_with_warnings_then_used(
    rospy_node: Any, spawn: Spawn, monkeypatch: pytest.MonkeyPatch
) -> None:
    world = _world(spawn, "--hold", "tf")
    with pytest.raises(RosError, match=r"^no TF transform from 'laser' to 'camera' within 0.5 s$"):
        lookup_extrinsic("laser", "camera", WaitPolicy(timeout_s=0.5))
    started = time.monotonic()
    stopped = lookup_extrinsic(
        "laser", "camera", WaitPolicy(), stopped=lambda: time.monotonic() - started > 0.3
    )
    assert stopped is None
    warnings: list[str] = []
    monkeypatch.setattr(rospy_node, "logwarn", warnings.append)
    publish = threading.Timer(0.5, world.send, ["start tf"])  # TF comes 0.5 s into the wait
    publish.start()
    try:
        late = lookup_extrinsic("laser", "camera", WaitPolicy(warn_every_s=0.1, poll_s=0.01))
    finally:
        publish.join()
    assert late is not None
    np.testing.assert_allclose(late.laser_to_camera.translation_m, [0.0, 0.3, 0.0], atol=1e-9)
    assert warnings
    assert warnings[0].startswith("still waiting for TF transform from 'laser' to 'camera' (")


def test_a_late_camera_info_is_waited_for_with_warnings(
    rospy_node: Any, spawn: Spawn, monkeypatch: pytest.MonkeyPatch
) -> None:
    warnings: list[str] = []
    monkeypatch.setattr(rospy_node, "logwarn", warnings.append)
    world = _world(spawn, "--hold", "camera_info")
    source = _source(wait=WaitPolicy(warn_every_s=0.2, poll_s=0.05))
    late = threading.Timer(1.0, world.send, ["start camera_info"])
    late.start()
    try:
        camera = source.wait_for_camera()
        assert camera is not None
        assert camera.width_px == 320
    finally:
        late.join()
        source.close()
    assert 2 <= len(warnings) <= 8
    assert warnings[0].startswith("still waiting for camera_info on /camera/camera_info (")
