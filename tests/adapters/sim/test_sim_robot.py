"""The simulated robot: exact kinematics, sim time, the ports, collisions, determinism."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from lcfusion.adapters.sim.scenario import Scenario
from lcfusion.adapters.sim.simulator import camera_model_for
from lcfusion.core.ports import Clock, RobotBase, SensorSource
from lcfusion.core.types import Twist
from lcfusion.errors import SimulationError


def test_camera_model_uses_the_vertical_fov_and_square_pixels() -> None:
    camera = camera_model_for(640, 480, 90.0, "cam")
    assert camera.fx == camera.fy == pytest.approx(240.0)
    assert (camera.cx, camera.cy) == (319.5, 239.5)


@pytest.mark.sim
class TestSimulatorPorts:
    def test_it_implements_the_sensor_source_robot_base_and_clock_ports(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room(), render=False)
        assert isinstance(sim, SensorSource)
        assert isinstance(sim, RobotBase)
        assert isinstance(sim, Clock)

    @pytest.mark.usefixtures("can_render")
    def test_reads_come_at_the_laser_rate_with_images_at_the_camera_rate(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room())
        frames = [sim.read() for _ in range(7)]
        stamps = [frame.stamp_s for frame in frames if frame is not None]
        np.testing.assert_allclose(stamps, np.arange(7) / 30.0)
        with_images = [f.image_stamp_s for f in frames if f is not None and f.image is not None]
        np.testing.assert_allclose(with_images, [0.0, 0.1, 0.2])
        image = frames[0].image if frames[0] is not None else None
        assert image is not None
        assert image.shape == (240, 320, 3)
        assert image.dtype == np.uint8

    def test_sleep_drives_the_robot_in_sim_time(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room(), render=False)
        sim.send(Twist(0.5, 0.0))
        sim.sleep(2.0)
        assert sim.now() == pytest.approx(2.0)
        frame = sim.read()
        assert frame is not None
        assert frame.stamp_s == pytest.approx(2.0)
        assert frame.pose is not None
        assert frame.pose.x_m == pytest.approx(1.0)
        assert frame.ground_truth == frame.pose
        # The wall ahead is now 1 m closer.
        assert frame.scan.ranges_m[180] == pytest.approx(2.9, abs=1e-6)

    def test_sleep_follows_a_closed_form_arc(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        # v = 0.5 m/s, ω = π/4 rad/s for 2 s (60 sub-steps): a quarter circle of radius 2/π.
        sim = make_sim(empty_room(), render=False)
        sim.send(Twist(0.5, math.pi / 4))
        sim.sleep(2.0)
        radius = 2.0 / math.pi
        pose = sim.true_pose
        assert (pose.x_m, pose.y_m, pose.theta_rad) == pytest.approx((radius, radius, math.pi / 2))

    def test_read_ends_after_the_duration(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room(), render=False, duration_s=0.1)
        frames = []
        while (frame := sim.read()) is not None:
            frames.append(frame)
        assert len(frames) == 4

    def test_driving_into_a_wall_counts_one_collision(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room(), render=False)
        sim.send(Twist(1.0, 0.0))
        sim.sleep(3.5)
        assert sim.collisions == 0
        sim.sleep(1.0)
        frame = sim.read()
        assert frame is not None
        assert sim.collisions == 1
        assert sim.blocked is True
        assert "wall_east" in sim.contact_geoms
        # Blocked just before the wall's inner face at x = 4 (robot radius 0.26 m).
        assert frame.pose is not None
        assert 4.0 - 0.26 - 0.04 < frame.pose.x_m < 4.0 - 0.26
        # Backing away frees it without counting another collision.
        sim.send(Twist(-0.5, 0.0))
        sim.sleep(0.5)
        assert not sim.blocked
        assert sim.collisions == 1

    def test_bad_commands_and_sleeps_are_rejected(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        sim = make_sim(empty_room(), render=False)
        with pytest.raises(SimulationError, match="finite"):
            sim.send(Twist(math.nan, 0.0))
        with pytest.raises(SimulationError, match=r"-1\.0 s"):
            sim.sleep(-1.0)
        with pytest.raises(SimulationError, match="render=False"):
            sim.render()

    @pytest.mark.usefixtures("can_render")
    def test_two_runs_with_one_seed_are_identical(
        self, empty_room: Callable[..., Scenario], make_sim: Callable[..., Any]
    ) -> None:
        scenario = empty_room(laser={"noise_std_m": 0.01})
        runs = []
        for _ in range(2):
            sim = make_sim(scenario, seed=11)
            sim.send(Twist(0.3, 0.4))
            sim.sleep(0.5)
            frame = sim.read()
            assert frame is not None
            assert frame.image is not None
            runs.append(frame)
        np.testing.assert_array_equal(runs[0].scan.ranges_m, runs[1].scan.ranges_m)
        assert runs[0].image is not None
        assert runs[1].image is not None
        np.testing.assert_array_equal(runs[0].image, runs[1].image)
