"""An output path that cannot be a folder is one ``error:`` line and exit 2, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from tests.bag_scenes import write_scene_bag

from lcfusion.app.cli import main

REPO = Path(__file__).resolve().parents[2]
FRAME = REPO / "examples" / "data" / "two_posters"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["navigate-2d", "--goal", "1", "1", "0", "--out", "{file}"], "is a file"),
        (["navigate-2d", "--goal", "1", "1", "0", "--timeout", "nan", "--out", "{dir}"], "finite"),
        (["navigate-2d", "--goal", "1", "1", "0", "--dwell", "nan", "--out", "{dir}"], "finite"),
        (["demo", "--seconds", "1", "--headless", "--out", "{file}"], "is a file"),
        (["eval", "sim", "--scenes", "1", "--out", "{file}"], "is a file"),
        (["localise", "--scan", str(FRAME / "scan.json"), "--plot", "{dir}"], "cannot write"),
    ],
    ids=["navigate-out-file", "navigate-timeout-nan", "navigate-dwell-nan", "demo-out-file",
         "eval-out-file", "localise-plot-dir"],
)  # fmt: skip
def test_an_output_that_cannot_be_written_is_one_error_line(
    tmp_path: Path, argv: list[str], expected: str
) -> None:
    file = tmp_path / "a_file"
    file.write_text("not a folder")
    args = [a.format(file=file, dir=tmp_path / "out") for a in argv]
    result = subprocess.run(
        [sys.executable, "-m", "lcfusion.app.cli", *args],
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    (line,) = [x for x in result.stderr.splitlines() if x.startswith("error: ")]
    assert expected in line
    assert file.read_text() == "not a folder"  # nothing already there is lost


@pytest.mark.parametrize("flag", ["--start", "--end"])
@pytest.mark.parametrize("value", ["nan", "inf"])
def test_a_bag_window_that_is_not_finite_is_one_error_line(
    tmp_path: Path, flag: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_scene_bag(tmp_path / "scene.bag", n_scans=2).path
    argv = ["detect-bag", str(bag), "--no-camera", "--quiet", "--out", str(tmp_path / "o")]
    assert main([*argv, flag, value]) == 2
    assert f"{flag} must be a finite number of seconds" in capsys.readouterr().err
