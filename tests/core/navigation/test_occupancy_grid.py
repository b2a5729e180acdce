"""The occupancy grid: what a scan marks, clears and leaves alone; growth; clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.core.navigation.occupancy_grid import MapConfig, OccupancyGrid
from lcfusion.core.types import LaserScan, Pose2D
from lcfusion.errors import NavigationError

CONFIG = MapConfig(resolution_m=0.1, margin_m=1.0)


def wall_scan(distance_m: float, n: int = 91, fov_rad: float = math.radians(90.0)) -> LaserScan:
    """A scan of an infinite wall ``distance_m`` ahead (x = d in the laser frame)."""
    bearings = -fov_rad / 2 + fov_rad / (n - 1) * np.arange(n)
    ranges = distance_m / np.cos(bearings)
    return LaserScan(0.0, "laser", -fov_rad / 2, fov_rad / (n - 1), 0.05, 10.0, ranges)


def grid_around_origin() -> OccupancyGrid:
    return OccupancyGrid.around(np.array([[0.0, 0.0], [3.0, 0.0]]), CONFIG)


def test_a_wall_is_marked_occupied_and_the_space_before_it_free() -> None:
    grid = grid_around_origin()
    for _ in range(3):
        grid.update(wall_scan(2.0), Pose2D(0.0, 0.0, 0.0))
    occupied = grid.occupied
    assert occupied[grid.cell_of(2.0, 0.0)]
    assert occupied[grid.cell_of(2.0, 0.5)]
    assert grid.log_odds[grid.cell_of(1.0, 0.0)] < 0.0  # crossed by beams: free
    assert grid.log_odds[grid.cell_of(2.6, 0.0)] == 0.0  # behind the wall: unknown
    assert grid.log_odds[grid.cell_of(0.5, -1.0)] == 0.0  # outside the aperture: unknown
    assert not occupied[grid.cell_of(1.0, 0.0)]


def test_the_pose_places_the_scan_in_the_world_frame() -> None:
    grid = OccupancyGrid.around(np.array([[0.0, 0.0], [0.0, 3.0]]), CONFIG)
    for _ in range(3):
        grid.update(wall_scan(2.0), Pose2D(0.0, 0.0, math.pi / 2))  # facing +y
    assert grid.occupied[grid.cell_of(0.0, 2.0)]
    assert not grid.occupied[grid.cell_of(0.9, 0.0)]


def test_invalid_beams_change_nothing_and_beams_without_return_clear_their_ray() -> None:
    grid = grid_around_origin()
    scan = wall_scan(2.0)
    ranges = np.full(scan.ranges_m.shape, np.nan)
    grid.update(
        LaserScan(0.0, "laser", scan.angle_min_rad, scan.angle_increment_rad, 0.05, 10.0, ranges),
        Pose2D(0.0, 0.0, 0.0),
    )
    assert not grid.log_odds.any()
    ranges = np.full(scan.ranges_m.shape, np.inf)
    grid.update(
        LaserScan(0.0, "laser", scan.angle_min_rad, scan.angle_increment_rad, 0.05, 10.0, ranges),
        Pose2D(0.0, 0.0, 0.0),
    )
    assert grid.log_odds[grid.cell_of(2.0, 0.0)] < 0.0
    assert not grid.occupied.any()


def test_a_cell_seen_wrongly_is_corrected_by_later_scans() -> None:
    grid = grid_around_origin()
    grid.update(wall_scan(1.5), Pose2D(0.0, 0.0, 0.0))  # a ghost wall, once
    assert grid.occupied[grid.cell_of(1.5, 0.0)]
    for _ in range(6):
        grid.update(wall_scan(2.5), Pose2D(0.0, 0.0, 0.0))
    assert not grid.occupied[grid.cell_of(1.5, 0.0)]
    assert grid.occupied[grid.cell_of(2.5, 0.0)]


def test_update_reports_how_many_cells_changed_state() -> None:
    grid = grid_around_origin()
    changed = grid.update(wall_scan(2.0), Pose2D(0.0, 0.0, 0.0))
    assert changed == int(grid.occupied.sum()) > 0
    assert grid.update(wall_scan(2.0), Pose2D(0.0, 0.0, 0.0)) == 0


def test_growing_keeps_the_cells_where_they_were_in_the_world() -> None:
    grid = grid_around_origin()
    for _ in range(3):
        grid.update(wall_scan(2.0), Pose2D(0.0, 0.0, 0.0))
    before = {(x, y): grid.occupied[grid.cell_of(x, y)] for x in (1.0, 2.0) for y in (-0.5, 0.3)}
    assert grid.grow_to_include(-4.0, 6.0)
    assert grid.contains(-4.0 - 0.9, 6.0 + 0.9)  # the point and its margin
    for (x, y), was in before.items():
        assert grid.occupied[grid.cell_of(x, y)] == was
    assert not grid.grow_to_include(-4.0, 6.0)


def test_clearance_is_the_distance_to_the_nearest_occupied_cell() -> None:
    grid = OccupancyGrid((0.0, 0.0), (20, 20), CONFIG)
    grid.add_virtual(np.array([[10, 10]]))
    clearance = grid.clearance_m()
    assert clearance[10, 10] == 0.0
    assert clearance[10, 13] == pytest.approx(0.3)
    assert clearance[14, 13] == pytest.approx(0.5)
    grid.clear_virtual()
    assert np.isinf(grid.clearance_m()).all()


def test_virtual_obstacles_are_occupied_until_cleared() -> None:
    grid = OccupancyGrid((0.0, 0.0), (5, 5), CONFIG)
    grid.add_virtual(np.array([[1, 2], [7, 7], [-1, 0]]))  # off-grid cells are ignored
    assert grid.has_virtual
    assert grid.occupied.sum() == 1
    assert grid.occupied[1, 2]
    grid.clear_virtual()
    assert not grid.has_virtual
    assert not grid.occupied.any()


def test_a_grid_needs_cells_and_finite_points() -> None:
    with pytest.raises(NavigationError, match="at least one cell"):
        OccupancyGrid((0.0, 0.0), (0, 4), CONFIG)
    with pytest.raises(NavigationError, match="finite"):
        OccupancyGrid.around(np.array([[0.0, math.nan]]), CONFIG)
