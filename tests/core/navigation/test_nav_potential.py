"""Potential fields: forces at hand-computed points, obstacle models, force → command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lcfusion.core.navigation.potential import (
    ObstacleModel,
    PotentialConfig,
    attractive_force,
    attractive_potential,
    force_to_twist,
    free_travel,
    obstacle_points,
    repulsive_force,
    repulsive_potential,
    select_heading,
)
from lcfusion.core.types import LaserScan
from lcfusion.errors import NavigationError


def _scan(ranges: list[float], angle_min: float, increment: float) -> LaserScan:
    return LaserScan(0.0, "laser", angle_min, increment, 0.05, 10.0, np.array(ranges))


def test_attractive_force_points_at_the_goal_with_the_thesis_magnitude() -> None:
    q, goal = np.array([1.0, 2.0]), np.array([4.0, 6.0])
    force = attractive_force(q, goal, 0.5)
    assert force == pytest.approx([1.5, 2.0])
    assert float(np.hypot(*force)) == pytest.approx(0.5 * 5.0)  # K_a·|q − q_g|
    assert attractive_potential(q, goal, 0.5) == pytest.approx(0.5 * 0.5 * 25.0)


def test_attractive_cap_limits_the_magnitude_not_the_direction() -> None:
    force = attractive_force(np.zeros(2), np.array([30.0, 40.0]), 1.0, cap=2.0)
    assert force == pytest.approx([1.2, 1.6])


def test_repulsive_force_at_hand_computed_distances() -> None:
    origin = np.zeros(2)
    # d = 1, ρ = 2: K_r·(1/d − 1/ρ)/d² = 0.5, pointing away from the obstacle at (1, 0)
    assert repulsive_force(origin, np.array([[1.0, 0.0]]), 1.0, 2.0) == pytest.approx([-0.5, 0.0])
    # d = 0.5: (2 − 0.5)/0.25 = 6, obstacle at (0, −0.5) pushes towards +y
    assert repulsive_force(origin, np.array([[0.0, -0.5]]), 1.0, 2.0) == pytest.approx([0.0, 6.0])
    assert repulsive_potential(origin, np.array([[1.0, 0.0]]), 1.0, 2.0) == pytest.approx(0.125)


def test_repulsion_vanishes_beyond_the_influence_distance() -> None:
    obstacles = np.array([[2.5, 0.0], [0.0, -3.0]])
    assert repulsive_force(np.zeros(2), obstacles, 1.0, 2.0) == pytest.approx([0.0, 0.0])
    assert repulsive_potential(np.zeros(2), obstacles, 1.0, 2.0) == 0.0


def test_robot_radius_is_subtracted_from_the_distance() -> None:
    # centre distance 1.3, radius 0.3 → d = 1 as in the first hand-computed case
    force = repulsive_force(np.zeros(2), np.array([[1.3, 0.0]]), 1.0, 2.0, radius_m=0.3)
    assert force == pytest.approx([-0.5, 0.0])


@given(x=st.floats(-2, 2), y=st.floats(-2, 2))
def test_forces_are_minus_the_gradient_of_the_potentials(x: float, y: float) -> None:
    obstacles = np.array([[0.7, 0.4], [-0.5, 1.1], [0.2, -0.9]])
    q = np.array([x, y])
    d = np.hypot(*(q[None, :] - obstacles).T)
    if d.min() < 0.1 or np.any(np.abs(d - 1.5) < 1e-3):
        return
    goal = np.array([3.0, -1.0])

    def potential(p: np.ndarray) -> float:
        return attractive_potential(p, goal, 0.8) + repulsive_potential(p, obstacles, 0.3, 1.5)

    h = 1e-6
    dx, dy = np.array([h, 0.0]), np.array([0.0, h])
    grad = np.array(
        [
            (potential(q + dx) - potential(q - dx)) / (2 * h),
            (potential(q + dy) - potential(q - dy)) / (2 * h),
        ]
    )
    force = attractive_force(q, goal, 0.8) + repulsive_force(q, obstacles, 0.3, 1.5)
    assert force == pytest.approx(-grad, rel=1e-4, abs=1e-4)


def test_thesis_sectors_keep_the_closest_return_of_each_third() -> None:
    # 180° in 7 beams of 30°: right sector −90..−30, front −30..30, left 30..90
    scan = _scan([2.0, 1.5, 3.0, 1.0, 3.0, 0.8, 2.5], -math.pi / 2, math.pi / 6)
    obstacles, weights = obstacle_points(scan, PotentialConfig())
    assert weights is None
    expected = [
        (1.5 * math.cos(-math.pi / 3), 1.5 * math.sin(-math.pi / 3)),
        (1.0, 0.0),
        (0.8 * math.cos(math.pi / 3), 0.8 * math.sin(math.pi / 3)),
    ]
    assert obstacles == pytest.approx(np.array(expected))


def test_clusters_split_at_range_jumps_and_keep_each_closest_return() -> None:
    ranges = [1.0, 0.9, 1.0, 3.0, 3.05, 3.0]
    scan = _scan(ranges, -0.05, 0.02)
    config = PotentialConfig(obstacle_model=ObstacleModel.CLUSTERS, cluster_jump_m=0.3)
    obstacles, _ = obstacle_points(scan, config)
    assert np.hypot(*obstacles.T) == pytest.approx([0.9, 3.0])


def test_beam_model_keeps_returns_within_rho_weighted_by_beam_width() -> None:
    scan = _scan([0.5, 2.0, math.inf, 0.7], 0.0, 0.01)
    config = PotentialConfig(obstacle_model=ObstacleModel.BEAMS, influence_m=1.0)
    obstacles, weights = obstacle_points(scan, config)
    assert np.hypot(*obstacles.T) == pytest.approx([0.5, 0.7])
    assert weights is not None
    assert weights == pytest.approx([0.01, 0.01])


def test_force_ahead_drives_straight_and_force_left_turns_left() -> None:
    config = PotentialConfig(k_linear=0.5, max_linear_mps=0.4, k_angular=2.0)
    ahead = force_to_twist(np.array([0.6, 0.0]), config)
    assert (ahead.linear_mps, ahead.angular_radps) == pytest.approx((0.3, 0.0))
    left = force_to_twist(np.array([0.0, 5.0]), config)
    assert left.linear_mps == pytest.approx(0.4)
    assert left.angular_radps == pytest.approx(config.max_angular_radps)


def test_heading_scaling_stops_forward_motion_for_a_force_behind() -> None:
    config = PotentialConfig(heading_scaling=True)
    behind = force_to_twist(np.array([-1.0, 0.1]), config)
    assert behind.linear_mps == 0.0
    assert behind.angular_radps > 0.0


def test_non_finite_force_raises() -> None:
    with pytest.raises(NavigationError, match="force must be finite"):
        force_to_twist(np.array([math.nan, 0.0]), PotentialConfig())


def test_free_travel_of_a_disc_towards_a_point() -> None:
    point = np.array([[2.0, 0.0]])
    travel = free_travel(point, np.array([0.0, math.pi / 2, math.atan2(0.3, 2.0)]), 0.5)
    assert travel[0] == pytest.approx(1.5)
    assert math.isinf(travel[1])
    # lateral offset 2·sin(α) with α = atan(0.3/2): travel = s − √(r² − lat²)
    alpha = math.atan2(0.3, 2.0)
    s = 2.0 * math.cos(alpha)
    lateral = 2.0 * math.sin(alpha)
    assert travel[2] == pytest.approx(s - math.sqrt(0.25 - lateral**2))


def test_heading_selection_goes_through_the_gap_nearest_the_goal() -> None:
    # a wall 1 m ahead from y = −2 to 2 except a 1.2 m gap centred at y = 0.8
    ys = np.arange(-2.0, 2.01, 0.05)
    wall = np.array([[1.0, y] for y in ys if not 0.2 < y < 1.4])
    heading = select_heading(wall, 0.0, 0.3, 2.0, (-math.pi / 2, math.pi / 2), math.radians(2))
    assert math.atan2(0.2, 1.0) < heading < math.atan2(1.4, 1.0)
    assert free_travel(wall, np.array([heading]), 0.3)[0] > 1.5  # it passes the wall
