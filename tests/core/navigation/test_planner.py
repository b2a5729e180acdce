"""The grid planner: costs, paths through gaps, blocked goals, connectivity."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.navigation.planner import cell_costs, plan_path


def wall_with_gaps(gaps: dict[int, int], rows: int = 40, cols: int = 40) -> np.ndarray:
    """Costs of a grid with a horizontal wall at row 20, open at ``{col: width}``."""
    costs = np.ones((rows, cols))
    costs[20, :] = np.inf
    for col, width in gaps.items():
        costs[20, col : col + width] = 1.0
    return costs


def test_costs_are_infinite_inside_the_lethal_radius_and_fall_to_one_beyond_the_inflation() -> None:
    clearance = np.array([[0.1, 0.3, 0.35, 0.6, 2.0]])
    costs = cell_costs(clearance, lethal_m=0.3, inflation_m=0.5, weight=4.0)
    assert math.isinf(costs[0, 0])
    assert costs[0, 1] == 5.0  # at the lethal radius: 1 + weight
    assert 1.0 < costs[0, 3] < costs[0, 2] < 5.0
    assert costs[0, 4] == 1.0


def test_the_path_goes_through_the_only_gap() -> None:
    costs = wall_with_gaps({33: 2})
    path = plan_path(costs, (5, 5), (35, 5), 0.1)
    assert path is not None
    assert tuple(path[0]) == (5, 5)
    assert tuple(path[-1]) == (35, 5)
    crossing = path[path[:, 0] == 20]
    assert crossing.size
    assert set(crossing[:, 1]) <= {33, 34}


def test_a_cheaper_gap_is_preferred_over_a_shorter_costly_one() -> None:
    costs = wall_with_gaps({5: 2, 25: 2})
    costs[19:22, 5:7] = 50.0  # the near gap is costly (e.g. close to obstacles)
    path = plan_path(costs, (5, 5), (35, 5), 0.1)
    assert path is not None
    assert set(path[path[:, 0] == 20][:, 1]) <= {25, 26}


def test_no_path_when_the_goal_is_walled_off_blocked_or_off_the_grid() -> None:
    closed = wall_with_gaps({})
    assert plan_path(closed, (5, 5), (35, 5), 0.1) is None
    assert plan_path(np.ones((10, 10)), (1, 1), (20, 1), 0.1) is None
    blocked_goal = np.ones((10, 10))
    blocked_goal[8, 8] = np.inf
    assert plan_path(blocked_goal, (1, 1), (8, 8), 0.1) is None


def test_a_start_within_the_lethal_radius_can_still_be_left() -> None:
    costs = np.ones((10, 10))
    costs[0:3, 0:3] = np.inf
    assert plan_path(costs, (1, 1), (8, 8), 0.1) is None
    path = plan_path(costs, (1, 1), (8, 8), 0.1, start_radius_cells=1)
    assert path is not None
    assert tuple(path[0]) == (1, 1)
    assert tuple(path[-1]) == (8, 8)
    assert plan_path(costs, (4, 4), (4, 4), 0.1) is not None  # start == goal


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_every_path_is_8_connected_through_free_cells(seed: int) -> None:
    rng = np.random.default_rng(seed)
    costs = np.where(rng.random((25, 25)) < 0.25, np.inf, 1.0 + rng.random((25, 25)))
    costs[0, 0] = costs[24, 24] = 1.0
    path = plan_path(costs, (0, 0), (24, 24), 0.1)
    if path is None:
        return
    steps = np.abs(np.diff(path, axis=0))
    assert (steps.max(axis=1) == 1).all()
    assert np.isfinite(costs[path[:, 0], path[:, 1]]).all()
