"""An occupancy grid the robot builds from its own scans as it drives.

The grid is world (odometry) frame: cell (row, col) covers
x ∈ [x0 + col·res, x0 + (col + 1)·res), y ∈ [y0 + row·res, y0 + (row + 1)·res), metres, with
(x0, y0) its origin and res its resolution. Each cell holds a log-odds of being occupied,
starting at 0 (unknown). A scan taken at a pose updates it: the cells the beams cross before their
returns (the polygon the rays sweep, filled at once) get ``log_odds_miss``, the cell of a
return ``log_odds_hit``; a
beam with no return (``+inf``, or beyond the laser's range) clears its ray, one that is
invalid (NaN, below the laser's minimum) is skipped. Log-odds are clamped, so a cell seen
wrongly can be corrected by later scans (noise, a moved object). A cell is *occupied* once
its log-odds exceeds ``occupied_log_odds``, or when it was marked a virtual obstacle
(:meth:`OccupancyGrid.add_virtual`: the planner's memory of where the robot could not pass,
kept apart from what the laser saw).

:meth:`OccupancyGrid.clearance_m` is the distance from each cell's centre to the nearest
occupied cell's centre (a Euclidean distance transform); the planner inflates obstacles with
it by the robot's radius.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.types import BoolArray, FloatArray, IntArray, LaserScan, Pose2D
from lcfusion.errors import NavigationError

__all__ = ["MapConfig", "OccupancyGrid"]

#: Fractional bits of the polygon's vertices handed to OpenCV (1/16 of a cell).
_SHIFT = 4
_SUBPIXEL = 1 << _SHIFT


class MapConfig(BaseModel):
    """How the occupancy grid is laid out and updated.

    Attributes:
        resolution_m: side of a cell, metres.
        margin_m: the grid covers the box around the start and the goal grown by this on
            every side, metres (it grows when the robot or the goal leaves it).
        free_range_m: a beam clears the cells it crosses up to this range, metres (farther
            free space is left to later scans: it costs time and matters little).
        hit_range_m: returns farther than this do not mark cells occupied, metres.
        log_odds_hit: added to the cell of a return.
        log_odds_miss: added to a cell a beam crosses (negative).
        log_odds_min: lower clamp.
        log_odds_max: upper clamp.
        occupied_log_odds: a cell above this is occupied (0.4 ≈ probability 0.6).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    resolution_m: float = Field(default=0.05, gt=0.0)
    margin_m: float = Field(default=3.0, ge=0.0)
    free_range_m: float = Field(default=4.0, gt=0.0)
    hit_range_m: float = Field(default=8.0, gt=0.0)
    log_odds_hit: float = Field(default=0.9, gt=0.0)
    log_odds_miss: float = Field(default=-0.4, lt=0.0)
    log_odds_min: float = Field(default=-2.0, lt=0.0)
    log_odds_max: float = Field(default=3.5, gt=0.0)
    occupied_log_odds: float = Field(default=0.4, gt=0.0)


class OccupancyGrid:
    """A log-odds occupancy grid, world frame (see the module docstring for the layout).

    Args:
        origin_xy: world position of the corner of cell (0, 0), metres.
        shape: (rows, cols).
        config: layout and update parameters (its resolution is the grid's).
    """

    def __init__(
        self, origin_xy: tuple[float, float], shape: tuple[int, int], config: MapConfig
    ) -> None:
        if shape[0] < 1 or shape[1] < 1:
            raise NavigationError(f"an occupancy grid needs at least one cell, got {shape}")
        self.config = config
        self.resolution_m = config.resolution_m
        self.origin_xy = (float(origin_xy[0]), float(origin_xy[1]))
        self.log_odds: FloatArray = np.zeros(shape, dtype=np.float64)
        self.virtual: BoolArray = np.zeros(shape, dtype=bool)
        self._clearance: FloatArray | None = None

    @classmethod
    def around(cls, points_xy: FloatArray, config: MapConfig) -> OccupancyGrid:
        """A grid covering ``points_xy`` (M, 2), world frame, with ``config.margin_m`` around."""
        pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] == 0 or not np.isfinite(pts).all():
            raise NavigationError("an occupancy grid needs finite points to cover")
        res = config.resolution_m
        low = np.floor((pts.min(axis=0) - config.margin_m) / res) * res
        high = pts.max(axis=0) + config.margin_m
        cols, rows = (np.ceil((high - low) / res).astype(int) + 1).tolist()
        return cls((float(low[0]), float(low[1])), (rows, cols), config)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        rows, cols = self.log_odds.shape
        return int(rows), int(cols)

    @property
    def occupied(self) -> BoolArray:
        """(rows, cols) cells whose log-odds exceeds the occupied threshold, or virtual."""
        return np.asarray((self.log_odds > self.config.occupied_log_odds) | self.virtual)

    @property
    def has_virtual(self) -> bool:
        """Whether any cell is a virtual obstacle."""
        return bool(self.virtual.any())

    def add_virtual(self, cells: IntArray) -> None:
        """Mark ``cells`` (K, 2) as (row, col) virtual obstacles; off-grid cells are ignored."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        rows, cols = self.shape
        on = (c[:, 0] >= 0) & (c[:, 0] < rows) & (c[:, 1] >= 0) & (c[:, 1] < cols)
        self.virtual[c[on, 0], c[on, 1]] = True
        self._clearance = None

    def clear_virtual(self) -> None:
        """Drop every virtual obstacle."""
        if self.has_virtual:
            self.virtual[:] = False
            self._clearance = None

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether the world point lies on the grid."""
        row, col = self.cell_of(x_m, y_m)
        rows, cols = self.shape
        return 0 <= row < rows and 0 <= col < cols

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the cell holding the world point (possibly off the grid)."""
        row, col, _ = self.cells_of(np.array([x_m]), np.array([y_m]))
        return int(row[0]), int(col[0])

    def cell_centres(self, cells: IntArray) -> FloatArray:
        """World (x, y) of the centres of ``cells`` (K, 2) given as (row, col), metres."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        res = self.resolution_m
        return np.column_stack(
            [self.origin_xy[0] + (c[:, 1] + 0.5) * res, self.origin_xy[1] + (c[:, 0] + 0.5) * res]
        )

    def grow_to_include(self, x_m: float, y_m: float) -> bool:
        """Enlarge the grid, keeping what it holds, so the point and its margin are on it.

        The new cells line up with the old ones. Returns whether the grid grew.
        """
        res = self.resolution_m
        x0, y0 = self.origin_xy
        rows, cols = self.shape
        margin = self.config.margin_m
        left = min(0, math.floor((x_m - margin - x0) / res))
        bottom = min(0, math.floor((y_m - margin - y0) / res))
        right = max(cols, math.ceil((x_m + margin - x0) / res))
        top = max(rows, math.ceil((y_m + margin - y0) / res))
        if (left, bottom, right, top) == (0, 0, cols, rows):
            return False
        grown = np.zeros((top - bottom, right - left), dtype=np.float64)
        grown[-bottom : -bottom + rows, -left : -left + cols] = self.log_odds
        virtual = np.zeros(grown.shape, dtype=bool)
        virtual[-bottom : -bottom + rows, -left : -left + cols] = self.virtual
        self.log_odds, self.virtual = grown, virtual
        self.origin_xy = (x0 + left * res, y0 + bottom * res)
        self._clearance = None
        return True

    def update(self, scan: LaserScan, pose: Pose2D, laser_offset_x_m: float = 0.0) -> int:
        """Fold one scan, taken at ``pose`` (world frame), into the grid.

        The laser sits ``laser_offset_x_m`` ahead of the robot's centre, its axes aligned
        with the robot's. Returns how many cells changed between free/unknown and occupied.
        """
        cfg = self.config
        res = self.resolution_m
        ranges = np.asarray(scan.ranges_m, dtype=np.float64)
        bearings = scan.angle_min_rad + scan.angle_increment_rad * np.arange(ranges.size)
        no_return = (ranges == np.inf) | (np.isfinite(ranges) & (ranges > scan.range_max_m))
        valid = np.isfinite(ranges) & (ranges >= scan.range_min_m) & (ranges <= scan.range_max_m)
        heading = pose.theta_rad + bearings
        ox = pose.x_m + laser_offset_x_m * math.cos(pose.theta_rad)
        oy = pose.y_m + laser_offset_x_m * math.sin(pose.theta_rad)
        cos_h, sin_h = np.cos(heading), np.sin(heading)
        rows, cols = self.shape
        before = self.occupied

        # cleared cells: the polygon swept by the rays up to their returns (less one cell)
        # or the free range, filled at once; it holds the wedges between neighbouring beams
        free_len = np.where(valid, np.minimum(ranges - res, cfg.free_range_m), 0.0)
        free_len = np.maximum(np.where(no_return, cfg.free_range_m, free_len), 0.0)
        x0, y0 = self.origin_xy
        # OpenCV's pixel (col, row) has its centre at integer coordinates, a cell its centre
        # half a cell from its corner
        polygon = (
            np.column_stack(
                [
                    np.concatenate([[ox], ox + free_len * cos_h]) - x0,
                    np.concatenate([[oy], oy + free_len * sin_h]) - y0,
                ]
            )
            / res
            - 0.5
        )
        cleared = np.zeros((rows, cols), dtype=np.uint8)
        if (free_len > 0.0).any():
            fixed = np.round(polygon * _SUBPIXEL).astype(np.int32)
            cv2.fillPoly(cleared, [fixed], 1, lineType=cv2.LINE_8, shift=_SHIFT)

        # occupied cells: the returns within the hit range
        hit = valid & (ranges <= cfg.hit_range_m)
        hx = ox + ranges[hit] * cos_h[hit]
        hy = oy + ranges[hit] * sin_h[hit]
        hit_flat = self._flat_cells(hx, hy)

        flat = self.log_odds.reshape(-1)
        free = cleared.reshape(-1).astype(bool)
        free[hit_flat] = False
        flat[free] += cfg.log_odds_miss
        flat[np.unique(hit_flat)] += cfg.log_odds_hit
        np.clip(flat, cfg.log_odds_min, cfg.log_odds_max, out=flat)
        changed = int(np.count_nonzero(before != self.occupied))
        if changed:
            self._clearance = None
        return changed

    def clearance_m(self) -> FloatArray:
        """(rows, cols) distance from each cell's centre to the nearest occupied cell's, m.

        ``inf`` everywhere while nothing is occupied; 0 at occupied cells.
        """
        if self._clearance is None:
            # imported here, as the planner's graphs are: see planner.plan_path
            from scipy import ndimage

            occupied = self.occupied
            if not occupied.any():
                self._clearance = np.full(self.shape, np.inf)
            else:
                distance = ndimage.distance_transform_edt(~occupied)
                self._clearance = np.asarray(distance, dtype=np.float64) * self.resolution_m
        return self._clearance

    def cells_of(self, x_m: FloatArray, y_m: FloatArray) -> tuple[IntArray, IntArray, BoolArray]:
        """(rows, cols, on-grid) of the cells holding world points (any equal shapes)."""
        res = self.resolution_m
        rows, cols = self.shape
        col = np.floor((x_m - self.origin_xy[0]) / res).astype(np.int64)
        row = np.floor((y_m - self.origin_xy[1]) / res).astype(np.int64)
        on = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        return row, col, np.asarray(on)

    def _flat_cells(self, x_m: FloatArray, y_m: FloatArray) -> IntArray:
        row, col, on = self.cells_of(x_m, y_m)
        return np.asarray(row[on] * self.shape[1] + col[on], dtype=np.int64)
