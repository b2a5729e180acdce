"""The 2D kinematic simulator: ray casting, contacts, ports, the oracle detector."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.adapters.sim.kinematic2d import (
    Kinematic2DSim,
    LabelledObject,
    LaserSpec,
    World2D,
)
from lcfusion.adapters.sim.oracle import OracleDetector
from lcfusion.core.ports import Clock, RobotBase, SensorSource
from lcfusion.core.types import Pose2D, Twist
from lcfusion.errors import SimulationError


def test_laser_measures_a_wall_and_a_circle_at_known_distances() -> None:
    world = World2D.from_shapes(circles=[(0.0, 2.0, 0.25)], walls=[(3.0, -5.0, 3.0, 5.0)])
    sim = Kinematic2DSim(world, laser=LaserSpec(fov_deg=180.0, resolution_deg=1.0))
    scan = sim.scan()
    bearings = scan.bearings_rad()
    ahead = int(np.argmin(np.abs(bearings)))
    left = int(np.argmin(np.abs(bearings - math.pi / 2)))
    assert scan.ranges_m[ahead] == pytest.approx(3.0)
    assert scan.ranges_m[left] == pytest.approx(1.75)
    # a beam at 30° meets the wall at 3 / cos 30°
    b30 = int(np.argmin(np.abs(bearings + math.radians(30))))
    assert scan.ranges_m[b30] == pytest.approx(3.0 / math.cos(math.radians(30)))
    assert scan.n_beams == 181


def test_beams_beyond_range_report_inf() -> None:
    world = World2D.from_shapes(walls=[(9.0, -1.0, 9.0, 1.0)])
    scan = Kinematic2DSim(world, laser=LaserSpec(range_max_m=8.0)).scan()
    assert np.all(np.isinf(scan.ranges_m))


def test_culled_scan_equals_the_dense_ray_cast() -> None:
    rng = np.random.default_rng(3)
    circles = np.column_stack([rng.uniform(-4, 4, (60, 2)), rng.uniform(0.05, 0.4, 60)])
    world = World2D(circles, np.array([[-5.0, -5.0, 5.0, -5.0], [5.0, -5.0, 5.0, 5.0]]))
    for _ in range(20):
        origin = rng.uniform(-4, 4, 2)
        if world.clearance(origin[None])[0] < 0.0:
            continue
        a0 = rng.uniform(-math.pi, math.pi)
        inc = math.radians(0.5)
        fast = world.cast_scan(origin, a0, inc, 720, 6.0)
        dense = world.cast_rays(origin, a0 + inc * np.arange(720), 6.0)
        assert np.array_equal(np.isinf(fast), np.isinf(dense))
        finite = np.isfinite(dense)
        assert fast[finite] == pytest.approx(dense[finite])


def test_rotated_box_is_seen_at_its_face() -> None:
    world = World2D.from_shapes(boxes=[(2.0, 0.0, 1.0, 1.0, math.radians(45))])
    scan = Kinematic2DSim(world).scan()
    ahead = scan.ranges_m[int(np.argmin(np.abs(scan.bearings_rad())))]
    assert ahead == pytest.approx(2.0 - math.sqrt(0.5))


def test_driving_into_a_wall_stops_at_contact_and_counts_one_collision() -> None:
    world = World2D.from_shapes(walls=[(1.0, -2.0, 1.0, 2.0)])
    sim = Kinematic2DSim(world, robot_radius_m=0.25, substep_s=0.01)
    sim.send(Twist(0.5, 0.0))
    sim.sleep(3.0)
    assert sim.collisions == 1
    assert sim.in_contact
    assert sim.pose.x_m <= 0.75
    assert sim.pose.x_m > 0.74
    assert sim.now() == pytest.approx(3.0)
    sim.send(Twist(0.5, 0.0))  # pushing on is the same contact
    sim.sleep(1.0)
    assert sim.collisions == 1
    sim.send(Twist(0.0, 1.0))  # turning in place does not free it
    sim.sleep(1.0)
    sim.send(Twist(0.5, 0.0))
    sim.sleep(0.5)
    assert sim.collisions == 1
    frame = sim.read()
    assert frame is not None
    assert frame.collisions == 1


def test_free_motion_follows_the_exact_arc() -> None:
    sim = Kinematic2DSim(World2D(), substep_s=0.05)
    sim.send(Twist(1.0, 0.5))
    sim.sleep(2.0)
    assert (sim.pose.x_m, sim.pose.y_m) == pytest.approx(
        (2.0 * math.sin(1.0), 2.0 * (1.0 - math.cos(1.0)))
    )


def test_simulator_implements_the_ports_and_ends_after_its_duration() -> None:
    sim = Kinematic2DSim(World2D(), duration_s=0.2)
    assert isinstance(sim, SensorSource)
    assert isinstance(sim, RobotBase)
    assert isinstance(sim, Clock)
    assert sim.read() is not None
    sim.sleep(0.2)
    assert sim.read() is None


def test_start_inside_an_obstacle_is_rejected() -> None:
    world = World2D.from_shapes(circles=[(0.1, 0.0, 0.3)])
    with pytest.raises(SimulationError, match="overlaps an obstacle"):
        Kinematic2DSim(world, start=Pose2D(0.0, 0.0, 0.0))


def test_bad_geometry_is_rejected() -> None:
    with pytest.raises(SimulationError, match="radii must be positive"):
        World2D(np.array([[0.0, 0.0, -1.0]]))


def test_range_noise_is_seeded() -> None:
    world = World2D.from_shapes(walls=[(3.0, -5.0, 3.0, 5.0)])
    laser = LaserSpec(noise_std_m=0.01)
    a = Kinematic2DSim(world, laser=laser, seed=7).scan().ranges_m
    b = Kinematic2DSim(world, laser=laser, seed=7).scan().ranges_m
    assert np.array_equal(a, b)
    assert not np.allclose(a, Kinematic2DSim(world, laser=laser, seed=0).scan().ranges_m)


def test_oracle_reports_visible_objects_on_their_laser_clusters() -> None:
    world = World2D.from_shapes(
        walls=[(2.0, 0.5, 2.0, 1.5)],
        objects=[LabelledObject("carton", 2.0, 0.0, 0.2), LabelledObject("chair", 3.0, 1.0, 0.2)],
    )
    sim = Kinematic2DSim(world)
    frame = sim.read()
    assert frame is not None
    result = OracleDetector(sim, fov_deg=90.0)(frame)
    detections = result.detections
    assert [d.label for d in detections] == ["carton"]  # the chair is behind the wall
    # On the laser's own cluster: its nearest return and its centroid's bearing.
    assert detections[0].distance_m == pytest.approx(1.8, abs=0.005)
    assert detections[0].bearing_rad == pytest.approx(0.0, abs=1e-6)
    assert detections[0].cluster in result.clusters
