"""Fixtures for the simulator tests: skip cleanly where MuJoCo or a GL backend is missing."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
from tests.sim_support import require_mujoco, require_rendering

from lcfusion.adapters.sim.scenario import Scenario, parse_scenario


def _empty_room(**overrides: Any) -> Scenario:
    data: dict[str, Any] = {
        "name": "test_room",
        "room": {"x_min_m": -1.0, "x_max_m": 4.0, "y_min_m": -2.0, "y_max_m": 2.0},
        "laser": {"noise_std_m": 0.0},
        "camera": {"width_px": 320, "height_px": 240},
        "mission": {"goal": {"x_m": 3.0, "y_m": 0.0}, "time_limit_s": 5.0},
    }
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return parse_scenario(data)


@pytest.fixture
def empty_room() -> Callable[..., Scenario]:
    """A factory of 5 m × 4 m rooms (x ∈ [-1, 4], y ∈ [-2, 2]), no obstacles, noiseless laser.

    Keyword arguments replace (or, for mappings, update) top-level scenario sections.
    """
    return _empty_room


@pytest.fixture(scope="session")
def mujoco_module() -> Any:
    """The mujoco module, or a skip when it is not installed."""
    return require_mujoco()


@pytest.fixture(scope="session")
def can_render() -> None:
    """Skip when no headless OpenGL context (EGL or OSMesa) can be created."""
    require_rendering()


@pytest.fixture
def make_sim(mujoco_module: Any) -> Iterator[Callable[..., Any]]:
    """A factory of simulators that closes them after the test."""
    from lcfusion.adapters.sim.simulator import MujocoSimulator

    made: list[MujocoSimulator] = []

    def factory(scenario: Scenario, **kwargs: Any) -> MujocoSimulator:
        sim = MujocoSimulator(scenario, **kwargs)
        made.append(sim)
        return sim

    yield factory
    for sim in made:
        sim.close()
