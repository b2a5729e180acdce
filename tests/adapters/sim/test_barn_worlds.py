"""BARN data: the worlds, the reference path lengths, the scoring formula, the simulator."""

from __future__ import annotations

from pathlib import Path

import pytest

from lcfusion.adapters.sim.barn import (
    BARN_ROBOT_RADIUS_M,
    BARN_START,
    BarnWorlds,
    barn_metric,
)
from lcfusion.errors import FormatError


def test_metric_follows_the_barn_formula() -> None:
    # t_opt = 10 / 2 = 5 s; faster than 2·t_opt is clipped to it, slower than 8·t_opt too
    assert barn_metric(True, 4.0, 10.0) == pytest.approx(0.5)
    assert barn_metric(True, 20.0, 10.0) == pytest.approx(0.25)
    assert barn_metric(True, 90.0, 10.0) == pytest.approx(0.125)
    assert barn_metric(False, 20.0, 10.0) == 0.0


def test_worlds_load_with_start_clear_of_every_cylinder(barn_worlds: BarnWorlds) -> None:
    assert len(barn_worlds) == 300
    world = barn_worlds.world(0)
    assert world.circles_m.shape == (209, 3)
    clearance = world.clearance([[BARN_START.x_m, BARN_START.y_m]])[0]
    assert clearance > BARN_ROBOT_RADIUS_M
    # start → path cells → goal is longer than the straight 10 m
    assert 10.0 < barn_worlds.path_length_m(0) < 15.0


def test_missing_world_raises(barn_worlds: BarnWorlds, tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="no world_300"):
        barn_worlds.world(300)
    with pytest.raises(FormatError, match="BARN cylinder file not found"):
        BarnWorlds(tmp_path)


def test_simulator_puts_the_jackal_at_the_start_of_the_world(barn_worlds: BarnWorlds) -> None:
    sim = barn_worlds.simulator(0)
    assert sim.pose == BARN_START
    assert sim.robot_radius_m == BARN_ROBOT_RADIUS_M
    assert sim.world.circles_m.shape == (209, 3)
    assert sim.now() == 0.0
