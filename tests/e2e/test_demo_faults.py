"""``lcfusion demo`` killed with SIGKILL anywhere, then ``--resume``d, ends as a whole run;
a resume refuses what it cannot continue (another scenario, other options, damaged records,
records that do not reproduce).

The demo runs in a process of its own (``demo_under_test.py``: the real CLI, MuJoCo, a
scripted classifier) on the shortened lab, 8 s of sim time.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from tests.kill_points import kill_after, lines_in
from tests.sim_support import require_rendering

pytestmark = [pytest.mark.sim, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
DEMO = HERE / "demo_under_test.py"
SHORT_LAB = HERE / "short_lab.yaml"
REPO = HERE.parents[1]
#: Seeds of the kill points: each picks how many records the run has written when killed.
SEEDS = range(20)


def _argv(out: Path, *extra: str, scenario: Path = SHORT_LAB) -> list[str]:
    return [sys.executable, str(DEMO), str(scenario), "--seconds", "8", "--out", str(out),
            "--headless", "--quiet", *extra]  # fmt: skip


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _run(argv: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        argv, capture_output=True, text=True, timeout=300, check=False, env=_env(), cwd=REPO
    )


def _records(out: Path) -> list[dict[str, object]]:
    text = (out / "detections.jsonl").read_text(encoding="utf-8")
    return [{k: v for k, v in json.loads(x).items() if k != "timing_ms"} for x in text.splitlines()]


def _report(out: Path) -> dict[str, object]:
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert isinstance(report, dict)
    report.pop("wall_seconds")
    return report


def _pictures(out: Path) -> dict[str, bytes]:
    return {
        str(path.relative_to(out)): path.read_bytes()
        for folder in ("stops", "clusters")
        for path in sorted((out / folder).glob("*.png"))
    }


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """One uninterrupted run: its folder and exit status."""
    require_rendering()
    out = tmp_path_factory.mktemp("whole") / "out"
    result = _run(_argv(out))
    assert result.returncode in (0, 1), result.stderr
    assert len(_records(out)) >= 20
    assert _pictures(out), "the run made no stop: nothing to compare the captures of"
    return out, result.returncode


def _kill_after(argv: list[str], records: Path, lines: int) -> None:
    kill_after(argv, records, lines, env=_env(), cwd=REPO)


@pytest.mark.parametrize("seed", SEEDS)
def test_a_demo_killed_anywhere_and_resumed_ends_as_the_whole_run(
    whole: tuple[Path, int], tmp_path: Path, seed: int
) -> None:
    whole_out, whole_code = whole
    out = tmp_path / "out"
    total = len(_records(whole_out))
    at = random.Random(seed).randrange(1, total)
    _kill_after(_argv(out), out / "detections.jsonl", at)
    assert 0 < lines_in(out / "detections.jsonl") < total, "the kill came too late to test"
    assert not (out / "report.json").exists()
    result = _run(_argv(out, "--resume"))
    assert result.returncode == whole_code, result.stderr
    assert _records(out) == _records(whole_out)
    assert _report(out) == _report(whole_out)
    assert (out / "trajectory.csv").read_bytes() == (whole_out / "trajectory.csv").read_bytes()
    assert _pictures(out) == _pictures(whole_out)
    assert (out / "camera.mp4").stat().st_size > 0


def test_a_resume_with_other_options_is_refused_naming_them(tmp_path: Path) -> None:
    require_rendering()
    out = tmp_path / "out"
    _kill_after(_argv(out), out / "detections.jsonl", 5)
    before = (out / "detections.jsonl").read_bytes()
    result = _run(_argv(out, "--resume", "--no-video"))
    assert result.returncode == 2
    assert result.stderr.startswith("error: --resume into")
    assert "video: True then, False now" in result.stderr
    assert "Traceback" not in result.stderr
    assert (out / "detections.jsonl").read_bytes() == before


def test_a_resume_into_another_scenarios_folder_is_refused(tmp_path: Path) -> None:
    require_rendering()
    other = tmp_path / "other_lab.yaml"
    other.write_text(SHORT_LAB.read_text().replace("dwell_s: 3.0", "dwell_s: 2.0"))
    out = tmp_path / "out"
    _kill_after(_argv(out), out / "detections.jsonl", 5)
    result = _run(_argv(out, "--resume", scenario=other))
    assert result.returncode == 2
    assert "holds a run of another scenario" in result.stderr
    assert str(other) in result.stderr


def test_a_kept_record_that_the_run_does_not_reproduce_is_an_error(tmp_path: Path) -> None:
    require_rendering()
    out = tmp_path / "out"
    _kill_after(_argv(out), out / "detections.jsonl", 6)
    lines = (out / "detections.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
    record = json.loads(lines[2])
    record["stamp"] += 0.001
    lines[2] = json.dumps(record) + "\n"
    (out / "detections.jsonl").write_text("".join(lines[:5]), encoding="utf-8")
    result = _run(_argv(out, "--resume"))
    assert result.returncode == 2
    assert "record 3 (stamp" in result.stderr
    assert "does not reproduce here" in result.stderr
    assert "Traceback" not in result.stderr


def test_damage_before_the_last_record_is_named_not_dropped(tmp_path: Path) -> None:
    require_rendering()
    out = tmp_path / "out"
    _kill_after(_argv(out), out / "detections.jsonl", 6)
    lines = (out / "detections.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
    lines[1] = "{garbled\n"
    (out / "detections.jsonl").write_text("".join(lines[:5]), encoding="utf-8")
    result = _run(_argv(out, "--resume"))
    assert result.returncode == 2
    assert "line 2 is damaged" in result.stderr


def test_records_without_run_json_are_not_resumed(tmp_path: Path) -> None:
    require_rendering()
    out = tmp_path / "out"
    _kill_after(_argv(out), out / "detections.jsonl", 3)
    (out / "run.json").unlink()
    result = _run(_argv(out, "--resume"))
    assert result.returncode == 2
    assert "holds records but no run.json naming the scenario" in result.stderr
