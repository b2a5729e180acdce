"""The simulators' worlds as neutral maps for the pictures."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.adapters.sim.kinematic2d import LabelledObject, World2D
from lcfusion.adapters.sim.maps import scenario_map, world2d_map
from lcfusion.adapters.sim.scenario import load_scenario
from lcfusion.core.world_map import MapObject, WorldMap
from lcfusion.errors import NavigationError


def test_a_scenario_map_holds_its_walls_solids_objects_and_room() -> None:
    scenario = load_scenario()
    world = scenario_map(scenario)
    room, half = scenario.room, scenario.room.wall_thickness_m / 2
    assert world.segments_m.shape == (4, 4)
    assert world.segments_m[:, [0, 2]].min() == pytest.approx(room.x_min_m - half)
    assert world.segments_m[:, [1, 3]].max() == pytest.approx(room.y_max_m + half)
    assert len(world.polygons_m) + len(world.circles_m) == len(scenario.obstacles)
    assert [o.label for o in world.objects] == [o.label for o in scenario.objects]
    assert world.bounds_m is not None
    assert world.bounds_m[0] < room.x_min_m < room.x_max_m < world.bounds_m[2]
    for obj, spec in zip(world.objects, scenario.objects, strict=True):
        assert (obj.x_m, obj.y_m) == spec.position_m
        if obj.corners_m is not None:
            centre = obj.corners_m.mean(axis=0)
            np.testing.assert_allclose(centre, spec.position_m, atol=1e-9)


def test_a_world2d_map_lists_each_object_once() -> None:
    world = World2D.from_shapes(
        circles=[(1.0, 2.0, 0.3)], objects=[LabelledObject("carton", 3.0, 1.0, 0.25)]
    )
    assert world.circles_m.shape[0] == 2  # the object is an obstacle circle too
    drawn = world2d_map(world)
    np.testing.assert_array_equal(drawn.circles_m, [[1.0, 2.0, 0.3]])
    assert [(o.label, o.radius_m) for o in drawn.objects] == [("carton", 0.25)]
    assert drawn.bounds_m is None


def test_malformed_maps_are_refused() -> None:
    with pytest.raises(NavigationError, match="exactly one of radius_m, corners_m"):
        MapObject("cup", 0.0, 0.0)
    with pytest.raises(NavigationError, match="radii must be positive"):
        WorldMap(circles_m=np.array([[0.0, 0.0, -1.0]]))
    with pytest.raises(NavigationError, match="bounds must be"):
        WorldMap(bounds_m=(1.0, 0.0, 0.0, 1.0))
