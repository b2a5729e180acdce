"""Navigation: kinematics, potential fields, the map and its planner, and the controller.

Pure maths over the core types (:class:`~lcfusion.core.types.Pose2D`,
:class:`~lcfusion.core.types.Twist`, :class:`~lcfusion.core.types.LaserScan`); no I/O.

Who imports it: everyone (the missions, the simulators, benchmarks); it imports only the
rest of ``lcfusion.core``.
"""

from __future__ import annotations

from lcfusion.core.navigation.controller import (
    CONTROLLERS,
    ControllerConfig,
    ControllerName,
    ControlOutput,
    EscapeConfig,
    GoalConfig,
    GuardConfig,
    Mode,
    NavigationController,
    PControlConfig,
    ProgressConfig,
    SwitchConfig,
    WatchdogConfig,
    arc_free_distance,
)
from lcfusion.core.navigation.kinematics import (
    DiffDriveLimits,
    body_twist,
    clip_to_velocity_limits,
    integrate_pose,
    limit_twist,
    wheel_speeds,
    wrap_angle,
)
from lcfusion.core.navigation.map_planner import (
    Guidance,
    GuidanceStatus,
    MapPlanner,
    PlannerConfig,
)
from lcfusion.core.navigation.occupancy_grid import MapConfig, OccupancyGrid
from lcfusion.core.navigation.planner import cell_costs, plan_path
from lcfusion.core.navigation.potential import (
    ObstacleModel,
    PotentialConfig,
    attractive_force,
    attractive_potential,
    force_to_twist,
    obstacle_points,
    repulsive_force,
    repulsive_potential,
)
from lcfusion.core.navigation.trajectory import TrajectorySample, trajectory_arrays

__all__ = [
    "CONTROLLERS",
    "ControlOutput",
    "ControllerConfig",
    "ControllerName",
    "DiffDriveLimits",
    "EscapeConfig",
    "GoalConfig",
    "GuardConfig",
    "Guidance",
    "GuidanceStatus",
    "MapConfig",
    "MapPlanner",
    "Mode",
    "NavigationController",
    "ObstacleModel",
    "OccupancyGrid",
    "PControlConfig",
    "PlannerConfig",
    "PotentialConfig",
    "ProgressConfig",
    "SwitchConfig",
    "TrajectorySample",
    "WatchdogConfig",
    "arc_free_distance",
    "attractive_force",
    "attractive_potential",
    "body_twist",
    "cell_costs",
    "clip_to_velocity_limits",
    "force_to_twist",
    "integrate_pose",
    "limit_twist",
    "obstacle_points",
    "plan_path",
    "repulsive_force",
    "repulsive_potential",
    "trajectory_arrays",
    "wheel_speeds",
    "wrap_angle",
]
