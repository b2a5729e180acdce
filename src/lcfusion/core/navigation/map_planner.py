"""Map-driven guidance: the occupancy grid, the global path on it, and the subgoal to follow.

:class:`MapPlanner` is the controller's memory of the world. Every step it folds the scan
into its :class:`~lcfusion.core.navigation.occupancy_grid.OccupancyGrid` (world/odometry
frame) and decides whether to plan again:

* there is no path yet, or the last attempt found none;
* the grid changed and the path within ``check_ahead_m`` now crosses a lethal cell
  (blocked: replanned at once);
* the grid changed and ``replan_interval_s`` has passed since the last plan;
* the robot is farther than ``off_path_m`` from its path.

The potential field then steers towards a *subgoal*: the farthest point of the path, at most
``lookahead_m`` along it from the path point nearest the robot, that the robot can see in a
straight line on the map (every cell of the segment clear of the lethal radius; at least the
point ``min_lookahead_m`` along). Through a gap, the subgoal lies beyond the gap, so the robot
aims through it rather than at the path's corner before it. The field's local minima were
what made the reactive controller fail in dense worlds; a subgoal on a path through known
free space does not lead into a dead end, because the path already goes around it.

Where the path ahead passes within ``narrow_margin_m`` of the lethal radius (a gap barely
wider than the robot), the guidance says so (``narrow``) and the controller follows the
straight line to the subgoal closely (turning in place first) instead of letting the field's
repulsion and the guard push it about in the gap.

When the controller finds the robot stalled on its path (it cannot pass where the map says it
can: a gap narrower than it looked, an obstacle the laser misses), :meth:`MapPlanner.block_ahead`
marks the next stretch of the path as a virtual obstacle and the planner goes around it. When
no path exists with the virtual obstacles, they are dropped and the planner tries again
without them, then with a lethal radius squeezed by ``squeeze_padding_m`` (range noise and
odometry drift smear obstacles over a gap that is open in the world).

When no path exists the planner keeps trying (the robot stopped) for ``no_path_timeout_s``,
in case a scan was wrong; after that it reports that the goal cannot be reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.geometry import arc_lengths
from lcfusion.core.navigation.occupancy_grid import MapConfig, OccupancyGrid
from lcfusion.core.navigation.planner import cell_costs, plan_path
from lcfusion.core.types import BoolArray, FloatArray, IntArray, LaserScan, Pose2D

__all__ = ["Guidance", "GuidanceStatus", "MapPlanner", "PlannerConfig"]


class PlannerConfig(BaseModel):
    """The map, the global planner and the subgoal.

    Attributes:
        enabled: plan on a map (lcfusion's controller); ``False`` is the purely reactive
            field (``ControllerConfig.reactive()``, and the thesis).
        map: the occupancy grid's layout and update.
        lethal_padding_m: the lethal radius is the robot's radius plus this, metres (a cell's
            clearance is measured between cell centres, so it errs by up to half a cell's
            diagonal; negative values let paths through gaps the disc may not fit).
        squeeze_padding_m: … plus this instead, when no path exists with the padding above,
            metres: range noise spreads an obstacle's returns over the cells around it, and
            can close a gap on the map that the robot fits through (the narrow-passage
            follower then centres it from the scan).
        inflation_m: beyond the lethal radius the cost falls to 1 over this, metres.
        cost_weight: the extra cost of a cell at the lethal radius.
        replan_interval_s: the least time between plans while the path is not blocked, s.
        check_ahead_m: the length of path checked for blocked cells after a map change, m.
        off_path_m: replan when the robot is farther than this from its path, metres.
        lookahead_m: the subgoal's largest distance along the path, metres.
        min_lookahead_m: its smallest, metres.
        block_length_m: how much of the path ahead of the robot a stall blocks, metres.
        narrow_margin_m: the path is narrow where its clearance is below the lethal radius
            plus this, metres.
        narrow_ahead_m: how much of the path ahead is checked for narrowness, metres.
        narrow_speed_mps: the speed through a narrow passage, m/s.
        narrow_turn_rad: through a narrow passage, a larger heading error to the subgoal is
            turned in place first, radians.
        no_path_timeout_s: how long the robot waits, stopped and replanning, before a
            missing path is final, seconds.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = True
    map: MapConfig = MapConfig()
    lethal_padding_m: float = 0.035
    squeeze_padding_m: float = -0.05
    inflation_m: float = Field(default=0.6, ge=0.0)
    cost_weight: float = Field(default=4.0, ge=0.0)
    replan_interval_s: float = Field(default=1.0, gt=0.0)
    check_ahead_m: float = Field(default=3.0, gt=0.0)
    off_path_m: float = Field(default=0.5, gt=0.0)
    lookahead_m: float = Field(default=2.0, gt=0.0)
    min_lookahead_m: float = Field(default=0.3, gt=0.0)
    block_length_m: float = Field(default=0.4, gt=0.0)
    narrow_margin_m: float = Field(default=0.1, ge=0.0)
    narrow_ahead_m: float = Field(default=1.0, ge=0.0)
    narrow_speed_mps: float = Field(default=0.7, gt=0.0)
    narrow_turn_rad: float = Field(default=0.3, gt=0.0)
    no_path_timeout_s: float = Field(default=3.0, ge=0.0)


class GuidanceStatus(str, Enum):
    """What the planner has for this step."""

    FOLLOW = "follow"  # a path: steer to the subgoal
    WAITING = "waiting"  # no path yet: stop and keep replanning
    NO_PATH = "no_path"  # no path for no_path_timeout_s: the goal cannot be reached


@dataclass(frozen=True)
class Guidance:
    """One step's guidance.

    Attributes:
        status: see :class:`GuidanceStatus`.
        subgoal_xy: the subgoal, world frame, metres (the goal itself without a path).
        remaining_m: path length from the robot to the goal, metres (NaN without a path).
        replanned: whether a new path was planned in this step.
        narrow: whether the path ahead runs through a narrow passage.
    """

    status: GuidanceStatus
    subgoal_xy: tuple[float, float]
    remaining_m: float
    replanned: bool
    narrow: bool = False


class MapPlanner:
    """The grid, the path and the subgoal of one goal (see the module docstring).

    Args:
        config: parameters.
        robot_radius_m: radius of the robot's disc, metres.
        laser_offset_x_m: the laser's position ahead of the robot's centre, metres.
    """

    def __init__(
        self, config: PlannerConfig, robot_radius_m: float, laser_offset_x_m: float = 0.0
    ) -> None:
        self.config = config
        self.robot_radius_m = robot_radius_m
        self.laser_offset_x_m = laser_offset_x_m
        self.grid: OccupancyGrid | None = None
        self.path_xy: FloatArray | None = None
        self.plans = 0
        self.blocks = 0
        self._goal_xy = (0.0, 0.0)
        self._path_cells: IntArray | None = None
        self._last_plan_s = -math.inf
        self._changed_since_plan = False
        self._no_path_since: float | None = None
        self._nearest = 0
        self._lethal_m = self._radius(config.lethal_padding_m)

    @property
    def lethal_m(self) -> float:
        """The lethal radius of the current path (of the last plan), metres: the robot's radius
        plus the padding, or plus the squeeze padding when only a squeezed path was found."""
        return self._lethal_m

    def _radius(self, padding_m: float) -> float:
        return max(0.0, self.robot_radius_m + padding_m)

    def reset(self, goal_xy: tuple[float, float], pose: Pose2D) -> None:
        """Start afresh for a new goal: a new grid around the robot and the goal, no path."""
        self._goal_xy = (float(goal_xy[0]), float(goal_xy[1]))
        self.grid = OccupancyGrid.around(
            np.array([[pose.x_m, pose.y_m], self._goal_xy]), self.config.map
        )
        self.path_xy = None
        self._path_cells = None
        self._last_plan_s = -math.inf
        self._changed_since_plan = True
        self._no_path_since = None
        self._nearest = 0

    def step(self, now_s: float, scan: LaserScan, pose: Pose2D) -> Guidance:
        """Update the map with ``scan`` (taken at ``pose``, world frame) and guide the robot."""
        if self.grid is None:
            self.reset(self._goal_xy, pose)
        grid = self.grid
        assert grid is not None
        grew = grid.grow_to_include(pose.x_m, pose.y_m)
        changed = grid.update(scan, pose, self.laser_offset_x_m) > 0 or grew
        self._changed_since_plan |= changed
        replanned = False
        if self._should_replan(now_s, pose, changed):
            replanned = True
            self._plan(now_s, pose)
        if self.path_xy is None:
            if self._no_path_since is None:
                self._no_path_since = now_s
            waited = now_s - self._no_path_since
            status = (
                GuidanceStatus.NO_PATH
                if waited >= self.config.no_path_timeout_s
                else GuidanceStatus.WAITING
            )
            return Guidance(status, self._goal_xy, math.nan, replanned)
        self._no_path_since = None
        subgoal, remaining = self._subgoal(pose)
        return Guidance(GuidanceStatus.FOLLOW, subgoal, remaining, replanned, self._narrow())

    def block_ahead(self) -> None:
        """The robot is stalled: block the next stretch of its path and plan again next step.

        The path cells from the robot's radius ahead of it to ``block_length_m`` beyond become
        virtual obstacles (inflated like real ones, so the gap they lie in closes).
        """
        grid = self.grid
        if grid is not None and self.path_xy is not None and self._path_cells is not None:
            path = self.path_xy[self._nearest :]
            cells = self._path_cells[self._nearest :]
            along = arc_lengths(path)
            start = self.robot_radius_m
            ahead = (along >= start) & (along <= start + self.config.block_length_m)
            if ahead.any():
                grid.add_virtual(cells[ahead])
                self.blocks += 1
        self._last_plan_s = -math.inf
        self._changed_since_plan = True

    def _should_replan(self, now_s: float, pose: Pose2D, changed: bool) -> bool:
        cfg = self.config
        if self.path_xy is None or self._path_cells is None:
            # without a path, try again whenever the map changed (at most every interval)
            return self._changed_since_plan and (
                now_s - self._last_plan_s >= min(cfg.replan_interval_s, 0.5) or self.plans == 0
            )
        if changed and self._blocked_ahead():
            return True
        if self._changed_since_plan and now_s - self._last_plan_s >= cfg.replan_interval_s:
            return True
        offset = np.hypot(self.path_xy[:, 0] - pose.x_m, self.path_xy[:, 1] - pose.y_m)
        return float(offset.min()) > cfg.off_path_m

    def _narrow(self) -> bool:
        """Whether the path within ``narrow_ahead_m`` runs close to the lethal radius."""
        assert self.grid is not None
        assert self._path_cells is not None
        res = self.grid.resolution_m
        cells = self._path_cells[
            self._nearest : self._nearest + 1 + math.ceil(self.config.narrow_ahead_m / res)
        ]
        clearance = self.grid.clearance_m()[cells[:, 0], cells[:, 1]]
        return bool((clearance < self.lethal_m + self.config.narrow_margin_m).any())

    def _blocked_ahead(self) -> bool:
        assert self.grid is not None
        assert self._path_cells is not None
        cells_ahead = max(1, math.ceil(self.config.check_ahead_m / self.grid.resolution_m))
        ahead = self._path_cells[self._nearest : self._nearest + cells_ahead]
        # the first cells are the robot's own: it may stand within the lethal radius
        skip = math.ceil(self.robot_radius_m / self.grid.resolution_m)
        ahead = ahead[skip:]
        if ahead.shape[0] == 0:
            return False
        clearance = self.grid.clearance_m()[ahead[:, 0], ahead[:, 1]]
        return bool((clearance < self.lethal_m).any())

    def _plan(self, now_s: float, pose: Pose2D) -> None:
        """Plan; without a path, drop the virtual obstacles, then squeeze the lethal radius,
        trying again after each."""
        grid = self.grid
        assert grid is not None
        grid.grow_to_include(*self._goal_xy)
        padded = self._radius(self.config.lethal_padding_m)
        cells = self._search(pose, padded)
        if cells is None and grid.has_virtual:
            grid.clear_virtual()
            cells = self._search(pose, padded)
        if cells is None:
            cells = self._search(pose, self._radius(self.config.squeeze_padding_m))
        self.plans += 1
        self._last_plan_s = now_s
        self._changed_since_plan = False
        self._nearest = 0
        if cells is None:
            self.path_xy, self._path_cells = None, None
            return
        xy = grid.cell_centres(cells)
        # the path's first point is the robot's own position, its last the goal itself
        xy[0] = (pose.x_m, pose.y_m)
        xy[-1] = self._goal_xy
        self.path_xy, self._path_cells = xy, cells

    def _search(self, pose: Pose2D, lethal_m: float) -> IntArray | None:
        """A path at the lethal radius ``lethal_m``, which becomes the current one."""
        grid = self.grid
        assert grid is not None
        cfg = self.config
        self._lethal_m = lethal_m
        costs = cell_costs(grid.clearance_m(), lethal_m, cfg.inflation_m, cfg.cost_weight)
        return plan_path(
            costs,
            grid.cell_of(pose.x_m, pose.y_m),
            grid.cell_of(*self._goal_xy),
            grid.resolution_m,
            start_radius_cells=math.ceil(lethal_m / grid.resolution_m),
        )

    def _subgoal(self, pose: Pose2D) -> tuple[tuple[float, float], float]:
        """The subgoal (see the module docstring) and the path's remaining length from the
        point nearest the robot (plus the robot's offset to it), metres."""
        path = self.path_xy
        assert path is not None
        # the nearest point is searched ahead of the last one only: the robot moves forward
        # along its path, and a path that folds back must not make it skip a loop
        window = path[self._nearest :]
        gaps = np.hypot(window[:, 0] - pose.x_m, window[:, 1] - pose.y_m)
        self._nearest += int(np.argmin(gaps))
        ahead = path[self._nearest :]
        along = arc_lengths(ahead)
        remaining = float(along[-1]) + float(gaps.min())
        cfg = self.config
        within = int(np.searchsorted(along, cfg.lookahead_m, side="right"))
        least = min(int(np.searchsorted(along, cfg.min_lookahead_m)), along.size - 1)
        candidates = ahead[least : max(within, least + 1)]
        visible = self._visible(pose, candidates)
        pick = int(np.flatnonzero(visible)[-1]) if visible.any() else 0
        target = candidates[pick]
        return (float(target[0]), float(target[1])), remaining

    def _visible(self, pose: Pose2D, targets: FloatArray) -> BoolArray:
        """Which ``targets`` (K, 2) the robot reaches in a straight line clear of the lethal
        radius on the map (the first ``robot_radius_m`` of each segment is not checked: the
        robot may stand within the lethal radius of what it is passing)."""
        grid = self.grid
        assert grid is not None
        res = grid.resolution_m
        dx = targets[:, 0] - pose.x_m
        dy = targets[:, 1] - pose.y_m
        length = np.hypot(dx, dy)
        steps = np.arange(self.robot_radius_m, float(length.max(initial=0.0)) + res, 0.5 * res)
        if steps.size == 0:
            return np.ones(targets.shape[0], dtype=bool)
        fraction = steps[None, :] / np.maximum(length[:, None], 1e-9)
        inside = fraction <= 1.0
        xs = pose.x_m + fraction * dx[:, None]
        ys = pose.y_m + fraction * dy[:, None]
        row, col, on = grid.cells_of(xs, ys)
        clearance = np.full(xs.shape, np.inf)
        clearance[on] = grid.clearance_m()[row[on], col[on]]
        blocked = inside & (clearance < self.lethal_m)
        return np.asarray(~blocked.any(axis=1))
