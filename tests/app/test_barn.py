"""BARN episodes on the mission loop: outcomes, the end rules, the bench script."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from lcfusion.adapters.sim.barn import BARN_GOAL, BarnWorlds, barn_controllers
from lcfusion.app.barn import run_barn_episode

REPO = Path(__file__).resolve().parents[2]


def test_both_controllers_run_a_world_to_a_valid_outcome(barn_worlds: BarnWorlds) -> None:
    configs = barn_controllers()
    lcfusion = run_barn_episode(barn_worlds, 90, configs["lcfusion"], record=True)
    assert lcfusion.status == "success"
    assert 0.0 < lcfusion.metric <= 0.5
    assert lcfusion.trajectory[0].mode == "p_control"
    thesis = run_barn_episode(barn_worlds, 90, configs["thesis"])
    assert thesis.status in {"success", "collision", "timeout"}
    assert thesis.metric == 0.0 or thesis.status == "success"


def test_the_first_contact_ends_the_episode_also_in_the_last_period(
    barn_worlds: BarnWorlds,
) -> None:
    thesis = barn_controllers()["thesis"]
    # the thesis' controller touches a cylinder of world 1 between 3.1 s and 3.2 s
    assert run_barn_episode(barn_worlds, 1, thesis).time_s == pytest.approx(3.2)
    last_period = run_barn_episode(barn_worlds, 1, thesis, timeout_s=3.2)
    assert last_period.status == "collision"
    assert last_period.time_s == pytest.approx(3.2)
    before = run_barn_episode(barn_worlds, 1, thesis, timeout_s=3.1)
    assert (before.status, before.metric) == ("timeout", 0.0)
    assert before.time_s == pytest.approx(3.1)


def test_success_is_the_first_frame_within_1_m_before_the_timeout(
    barn_worlds: BarnWorlds,
) -> None:
    lcfusion = barn_controllers()["lcfusion"]
    episode = run_barn_episode(barn_worlds, 90, lcfusion, record=True)
    assert episode.status == "success"
    assert episode.time_s == pytest.approx(10.8)
    last = episode.trajectory[-1]
    assert math.hypot(last.x_m - BARN_GOAL.x_m, last.y_m - BARN_GOAL.y_m) >= 1.0
    # reaching the goal at the timeout instant is a timeout, as in BARN's run.py
    at_timeout = run_barn_episode(barn_worlds, 90, lcfusion, timeout_s=10.8)
    assert (at_timeout.status, at_timeout.metric) == ("timeout", 0.0)
    assert run_barn_episode(barn_worlds, 90, lcfusion, record=False).trajectory == []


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
    assert summary["noise"] is False
    for name in ("thesis", "lcfusion", "lcfusion-reactive"):
        assert set(summary[name]) == {"success", "collisions", "timeouts", "no_path", "metric"}
        assert 0.0 <= summary[name]["success"] <= 1.0
    assert (tmp_path / "barn_world_090.png").stat().st_size > 10_000
    assert (tmp_path / "success_by_difficulty.png").stat().st_size > 10_000


@pytest.mark.slow
def test_bench_script_noise_runs_the_chosen_controllers_on_noisy_sensing(
    shared_data: Path, tmp_path: Path
) -> None:
    command = [sys.executable, str(REPO / "bench" / "barn.py"), "--json", "--noise"]
    command += ["--worlds", "90", "--workers", "1", "--controllers", "lcfusion", "--plots", ""]
    run = subprocess.run(
        [*command, "--out", str(tmp_path)], capture_output=True, text=True, check=True, timeout=120
    )
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["noise"] is True
    assert set(summary) == {"lcfusion", "worlds", "noise"}
    bad = subprocess.run(
        [*command, "--controllers", "lcfusion,dwa", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert bad.returncode == 2
    assert "error: --controllers: unknown dwa" in bad.stderr


@pytest.mark.slow
def test_bench_script_episodes_do_not_depend_on_the_number_of_workers(
    shared_data: Path, tmp_path: Path
) -> None:
    pytest.importorskip("ray", reason="more than one worker needs Ray")
    tables = []
    for workers in ("1", "2"):
        out = tmp_path / workers
        command = [sys.executable, str(REPO / "bench" / "barn.py"), "--worlds", "90-93"]
        command += ["--workers", workers, "--plots", "", "--out", str(out)]
        subprocess.run(command, capture_output=True, text=True, check=True, timeout=180)
        tables.append((out / "episodes.csv").read_text(encoding="utf-8"))
    assert tables[0] == tables[1]
    assert len(tables[0].splitlines()) == 1 + 4 * 3  # header, 4 worlds × 3 controllers
