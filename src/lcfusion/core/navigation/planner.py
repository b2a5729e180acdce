"""A global planner on the occupancy grid: Dijkstra over the 8-connected free cells.

Costs, as Nav2's inflation layer: a cell whose clearance (distance to the nearest occupied
cell, :meth:`~lcfusion.core.navigation.occupancy_grid.OccupancyGrid.clearance_m`) is below the
*lethal radius* cannot be entered; beyond it, a cell costs
1 + w·max(0, 1 − (clearance − lethal)/inflation)², so paths keep away from obstacles where
there is room and squeeze through a gap only where they must. A step between neighbouring
cells costs its length (one cell or √2 cells, metres) times the mean of the two cells' costs.
Unknown cells cost like free ones: the planner is optimistic about what it has not seen and
replans when a scan shows otherwise.

:func:`plan_path` returns the cells from the start to the goal (both included), or ``None``
when no path exists; :func:`cell_costs` builds the cost grid.
"""

from __future__ import annotations

import math

import numpy as np

from lcfusion.core.types import FloatArray, IntArray

__all__ = ["cell_costs", "plan_path"]

# (row, col) offsets of the four "forward" neighbours; the graph is undirected, so these
# give all eight connections.
_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


def cell_costs(
    clearance_m: FloatArray, lethal_m: float, inflation_m: float, weight: float
) -> FloatArray:
    """Per-cell traversal cost (≥ 1), ``inf`` for cells closer than ``lethal_m`` to an obstacle.

    Args:
        clearance_m: (rows, cols) distance to the nearest occupied cell, metres.
        lethal_m: the lethal radius, metres (the robot's radius, less the grid's rounding).
        inflation_m: the extra cost falls to 0 over this distance beyond the lethal radius, m.
        weight: the extra cost at the lethal radius.
    """
    excess = np.asarray(clearance_m, dtype=np.float64) - lethal_m
    with np.errstate(invalid="ignore"):
        falloff = np.clip(1.0 - excess / inflation_m, 0.0, 1.0) if inflation_m > 0 else 0.0
    cost = 1.0 + weight * np.square(falloff)
    return np.where(excess < 0.0, np.inf, cost)


def plan_path(
    costs: FloatArray,
    start: tuple[int, int],
    goal: tuple[int, int],
    cell_m: float,
    start_radius_cells: int = 0,
) -> IntArray | None:
    """The cheapest 8-connected path of cells from ``start`` to ``goal`` (row, col).

    Args:
        costs: (rows, cols) per-cell costs from :func:`cell_costs` (``inf``: blocked).
        start: the start cell, on the grid.
        goal: the goal cell; a blocked or off-grid goal has no path.
        cell_m: the side of a cell, metres (the path's cost is in metres · cost).
        start_radius_cells: blocked cells within this many cells (Chebyshev) of the start
            are entered at the highest cost on the grid: a robot standing within the lethal
            radius of an obstacle (passing close by it) must still be able to leave.

    Returns:
        (K, 2) cells from start to goal, or ``None`` when the goal cannot be reached.
    """
    # SciPy's sparse graphs are imported here, not with the module: ``import lcfusion`` reaches
    # this module through the controller, and they would add ≈ 30 MiB to every process
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rows, cols = costs.shape
    if not (0 <= goal[0] < rows and 0 <= goal[1] < cols):
        return None
    if not (0 <= start[0] < rows and 0 <= start[1] < cols):
        return None
    if not math.isfinite(float(costs[goal])):
        return None
    if start == goal:
        return np.array([start], dtype=np.int64)
    cost = np.array(costs, dtype=np.float64)
    finite = np.isfinite(cost)
    highest = float(cost[finite].max()) if finite.any() else 1.0
    k = max(0, start_radius_cells)
    near = (
        slice(max(0, start[0] - k), start[0] + k + 1),
        slice(max(0, start[1] - k), start[1] + k + 1),
    )
    cost[near] = np.where(np.isfinite(cost[near]), cost[near], highest)
    free = np.isfinite(cost)
    index = np.arange(rows * cols).reshape(rows, cols)
    sources: list[IntArray] = []
    targets: list[IntArray] = []
    weights: list[FloatArray] = []
    for dr, dc in _NEIGHBOURS:
        r0, r1 = 0, rows - dr
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        both = free[a] & free[b]
        step = cell_m * math.hypot(dr, dc)
        sources.append(index[a][both])
        targets.append(index[b][both])
        weights.append(step * 0.5 * (cost[a][both] + cost[b][both]))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(rows * cols, rows * cols),
    ).tocsr()
    start_index = int(index[start])
    goal_index = int(index[goal])
    distances, predecessors = dijkstra(
        graph, directed=False, indices=start_index, return_predecessors=True
    )
    if not math.isfinite(float(distances[goal_index])):
        return None
    chain = [goal_index]
    while chain[-1] != start_index:
        chain.append(int(predecessors[chain[-1]]))
    flat = np.array(chain[::-1], dtype=np.int64)
    return np.column_stack([flat // cols, flat % cols]).astype(np.int64)
