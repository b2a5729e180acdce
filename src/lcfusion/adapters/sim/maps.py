"""The simulators' worlds as neutral :class:`~lcfusion.core.world_map.WorldMap` descriptions.

:mod:`lcfusion.adapters.render` draws a ``WorldMap`` and knows nothing of the simulators;
these converters are the only place that knows both. World frame, metres.
"""

from __future__ import annotations

import numpy as np

from lcfusion.adapters.sim.kinematic2d import World2D
from lcfusion.adapters.sim.scenario import BoxShape, Scenario, box_corners
from lcfusion.core.types import FloatArray
from lcfusion.core.world_map import MapObject, WorldMap

__all__ = ["scenario_map", "world2d_map"]

#: Margin shown around a scenario's room, metres.
_ROOM_MARGIN_M = 0.3


def scenario_map(scenario: Scenario) -> WorldMap:
    """The map of a MuJoCo scenario: walls (at their centre lines), obstacles, objects, room."""
    room = scenario.room
    half = room.wall_thickness_m / 2.0
    x0, y0 = room.x_min_m - half, room.y_min_m - half
    x1, y1 = room.x_max_m + half, room.y_max_m + half
    walls = [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    circles: list[tuple[float, float, float]] = []
    polygons: list[FloatArray] = []
    for obstacle in scenario.obstacles:
        if isinstance(obstacle.geometry, BoxShape):
            polygons.append(box_corners(obstacle))
        else:
            circles.append((*obstacle.position_m, obstacle.geometry.radius_m))
    objects = []
    for obj in scenario.objects:
        x, y = obj.position_m
        if isinstance(obj.geometry, BoxShape):
            objects.append(MapObject(obj.label, x, y, corners_m=box_corners(obj)))
        else:
            objects.append(MapObject(obj.label, x, y, radius_m=obj.geometry.radius_m))
    margin = _ROOM_MARGIN_M
    return WorldMap(
        circles_m=np.asarray(circles, dtype=np.float64).reshape(-1, 3),
        polygons_m=polygons,
        segments_m=np.asarray(walls, dtype=np.float64),
        objects=objects,
        bounds_m=(
            room.x_min_m - margin,
            room.y_min_m - margin,
            room.x_max_m + margin,
            room.y_max_m + margin,
        ),
    )


def world2d_map(world: World2D) -> WorldMap:
    """The map of a 2D kinematic world: its circles, wall segments and labelled objects.

    ``World2D`` keeps each object as one more obstacle circle at the end of ``circles_m``;
    the map lists it once, as an object.
    """
    n_obstacles = world.circles_m.shape[0] - len(world.objects)
    return WorldMap(
        circles_m=world.circles_m[:n_obstacles],
        segments_m=world.segments_m,
        objects=[MapObject(o.label, o.x_m, o.y_m, radius_m=o.radius_m) for o in world.objects],
    )
