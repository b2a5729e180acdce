"""``detect-bag`` killed with SIGKILL anywhere, or stopped by a full disk, then ``--resume``d,
writes what one whole run writes: the same records (timings aside) and the same warnings,
each once."""

from __future__ import annotations

import dataclasses
import json
import random
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from tests.bag_scenes import scene_scan
from tests.kill_points import kill_after, lines_in

from lcfusion.adapters.ros.messages import scan_to_msg
from lcfusion.adapters.rosbag import BagWriter
from lcfusion.adapters.rosbag.reader import SCAN_TYPE
from lcfusion.app.bag_run import BagRunOptions
from lcfusion.app.bag_windows import window_folder
from lcfusion.app.bootstrap import plan_bag_windows

#: Seeds of the kill points: each picks how many records the run has written when killed.
SEEDS = range(20)
LOCALISE = ["--no-camera", "--no-frames", "--quiet"]


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """1500 scans at 10 Hz of an object drifting away, every 97th malformed (a warning)."""
    path = tmp_path_factory.mktemp("kill") / "long.bag"
    with BagWriter(path) as writer:
        for k in range(1500):
            scan = scene_scan(100.0 + 0.1 * k, object_x_m=1.0 + 0.002 * k)
            if k % 97 == 50:
                msg = scan_to_msg(scan, writer.message_types, k)
                broken = dataclasses.replace(msg, angle_max=msg.angle_max + 1.0)
                writer.write_message("/scan", SCAN_TYPE, broken, scan.stamp_s)
            else:
                writer.write_scan(scan)
    return path


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "lcfusion.app.cli", "detect-bag", *args]


def _records(out: Path) -> list[dict[str, object]]:
    text = (out / "detections.jsonl").read_text(encoding="utf-8")
    return [{k: v for k, v in json.loads(x).items() if k != "timing_ms"} for x in text.splitlines()]


@pytest.fixture(scope="module")
def whole(bag: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("whole") / "out"
    subprocess.run(_cli(str(bag), *LOCALISE, "--out", str(out)), check=True, timeout=120)
    return out


def _resume_to_the_whole_run(bag: Path, out: Path, whole: Path) -> None:
    """``--resume`` the run in ``out``: it must succeed and hold the whole run's records."""
    result = subprocess.run(
        _cli(str(bag), *LOCALISE, "--out", str(out), "--resume"),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert _records(out) == _records(whole)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_a_run_killed_anywhere_and_resumed_is_the_whole_run(
    bag: Path, whole: Path, tmp_path: Path, seed: int
) -> None:
    out = tmp_path / "out"
    total = len(_records(whole))
    at = random.Random(seed).randrange(1, total)
    kill_after(_cli(str(bag), *LOCALISE, "--out", str(out)), out / "detections.jsonl", at)
    assert 0 < lines_in(out / "detections.jsonl") < total, "the kill came too late to test"
    _resume_to_the_whole_run(bag, out, whole)
    warnings = (whole / "warnings.jsonl").read_text(encoding="utf-8")
    assert warnings.count("\n") == 15
    assert (out / "warnings.jsonl").read_text(encoding="utf-8") == warnings
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_a_run_in_windows_killed_anywhere_and_resumed_is_the_whole_run(
    bag: Path, whole: Path, tmp_path: Path, seed: int
) -> None:
    out = tmp_path / "out"
    argv = _cli(str(bag), *LOCALISE, "--out", str(out), "--window", "40")
    first = plan_bag_windows(bag, BagRunOptions(out_dir=out, no_camera=True), 40.0)[0]
    assert first.stop is not None
    records = window_folder(out / "long", first) / "detections.jsonl"
    kill_after(argv, records, random.Random(seed).randrange(1, first.stop - 20))
    assert not (out / "long" / "detections.jsonl").exists()
    result = subprocess.run(
        [*argv, "--resume"], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert _records(out / "long") == _records(whole)
    warnings = (whole / "warnings.jsonl").read_text(encoding="utf-8")
    assert (out / "long" / "warnings.jsonl").read_text(encoding="utf-8") == warnings


def _file_size_limit(limit: int) -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


@pytest.mark.slow
def test_a_full_disk_is_one_error_line_and_the_folder_resumes(
    bag: Path, whole: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    result = subprocess.run(
        _cli(str(bag), *LOCALISE, "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=lambda: _file_size_limit(64 * 1024),
    )
    assert result.returncode == 2
    assert result.stderr == f"error: cannot write {out / 'detections.jsonl'}: File too large\n"
    assert (out / "detections.jsonl").stat().st_size == 64 * 1024
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
    _resume_to_the_whole_run(bag, out, whole)
