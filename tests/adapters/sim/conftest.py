"""Fixtures for the simulator tests: skip cleanly where MuJoCo or a GL backend is missing."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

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
    from lcfusion.adapters.sim.simulator import import_mujoco

    pytest.importorskip("mujoco", reason="MuJoCo is not installed (pip install 'lcfusion[sim]')")
    return import_mujoco()


@pytest.fixture(scope="session")
def can_render(mujoco_module: Any) -> None:
    """Skip when no headless OpenGL context (EGL or OSMesa) can be created."""
    model = mujoco_module.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    try:
        renderer = mujoco_module.Renderer(model, 8, 8)
    except Exception as err:  # the GL backends raise assorted error types
        pytest.skip(f"no headless OpenGL for MuJoCo ({type(err).__name__}: {err})")
    renderer.close()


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
