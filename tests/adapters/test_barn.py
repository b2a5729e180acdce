"""BARN in the 2D simulator: data loading, the scoring formula, a smoke run, the bench script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lcfusion.adapters.sim.barn import (
    BARN_ROBOT_RADIUS_M,
    BARN_START,
    BarnWorlds,
    barn_controllers,
    barn_metric,
    run_barn_episode,
)
from lcfusion.errors import FormatError

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def worlds(shared_data: Path) -> BarnWorlds:
    return BarnWorlds(shared_data / "barn")


def test_metric_follows_the_barn_formula() -> None:
    # t_opt = 10 / 2 = 5 s; faster than 2·t_opt is clipped to it, slower than 8·t_opt too
    assert barn_metric(True, 4.0, 10.0) == pytest.approx(0.5)
    assert barn_metric(True, 20.0, 10.0) == pytest.approx(0.25)
    assert barn_metric(True, 90.0, 10.0) == pytest.approx(0.125)
    assert barn_metric(False, 20.0, 10.0) == 0.0


def test_worlds_load_with_start_clear_of_every_cylinder(worlds: BarnWorlds) -> None:
    assert len(worlds) == 300
    world = worlds.world(0)
    assert world.circles_m.shape == (209, 3)
    clearance = world.clearance([[BARN_START.x_m, BARN_START.y_m]])[0]
    assert clearance > BARN_ROBOT_RADIUS_M
    # start → path cells → goal is longer than the straight 10 m
    assert 10.0 < worlds.path_length_m(0) < 15.0


def test_missing_world_raises(worlds: BarnWorlds, tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="no world_300"):
        worlds.world(300)
    with pytest.raises(FormatError, match="BARN cylinder file not found"):
        BarnWorlds(tmp_path)


def test_both_controllers_run_a_world_to_a_valid_outcome(worlds: BarnWorlds) -> None:
    configs = barn_controllers()
    lcfusion = run_barn_episode(worlds, 90, configs["lcfusion"], record=True)
    assert lcfusion.status == "success"
    assert 0.0 < lcfusion.metric <= 0.5
    assert lcfusion.trajectory[0].mode == "p_control"
    thesis = run_barn_episode(worlds, 90, configs["thesis"])
    assert thesis.status in {"success", "collision", "timeout"}
    assert thesis.metric == 0.0 or thesis.status == "success"


@pytest.mark.slow
def test_bench_script_prints_the_json_contract_last(shared_data: Path, tmp_path: Path) -> None:
    run = subprocess.run(
        [
            sys.executable,
            str(REPO / "bench" / "barn.py"),
            "--json",
            "--worlds",
            "90-91",
            "--workers",
            "2",
            "--plots",
            "90",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["worlds"] == 2
    for name in ("thesis", "lcfusion"):
        assert set(summary[name]) == {"success", "collisions", "timeouts", "metric"}
        assert 0.0 <= summary[name]["success"] <= 1.0
    assert (tmp_path / "barn_world_090.png").stat().st_size > 10_000
