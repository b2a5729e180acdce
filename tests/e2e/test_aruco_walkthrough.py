"""The walk-through of docs/new-objects.md, end to end on the bundled ``aruco_box`` scenario:
run (the base model drives past the marked box), harvest, sort, fine-tune, run again (the
robot stops at the box)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lcfusion.adapters.classifiers.catalog import CACHE_ENV
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.sim.marker_texture import marker_face
from lcfusion.adapters.sim.scenario import load_scenario, resolve_texture_path
from lcfusion.app.cli import main

#: How near (metres, each axis) a track must lie to the box's centre to be sorted as the box.
NEAR_M = 0.5


def test_the_bundled_texture_is_marker_7_on_cardboard() -> None:
    scenario = load_scenario("aruco_box")
    (box,) = scenario.objects
    texture = load_image_rgb(resolve_texture_path(scenario, box.texture))
    assert (texture == marker_face(7, 256)).all()


def stops(report: Path) -> list[str]:
    return [str(stop["label"]) for stop in json.loads(report.read_text())["stops"]]


@pytest.mark.sim
@pytest.mark.torch
@pytest.mark.slow
@pytest.mark.usefixtures("sim_ready")
def test_teach_the_robot_the_marked_box_and_it_stops_there(tmp_path: Path) -> None:
    demo = ["demo", "aruco_box", "--headless", "--quiet", "--no-video"]
    crops = tmp_path / "crops"
    main([*demo, "--out", str(tmp_path / "run1"), "--save-crops", str(crops)])
    assert "aruco-box" not in stops(tmp_path / "run1" / "report.json")

    # Sort: the tracks that lie on the box are the new class.
    (box,) = load_scenario("aruco_box").objects
    data = tmp_path / "data" / "aruco-box"
    data.mkdir(parents=True)
    for sidecar_path in sorted(crops.glob("track-*/*.json")):
        x, y = json.loads(sidecar_path.read_text())["track_position_m"]
        if abs(x - box.position_m[0]) <= NEAR_M and abs(y - box.position_m[1]) <= NEAR_M:
            shutil.copy(sidecar_path.with_suffix(".png"), data / f"{sidecar_path.stem}.png")
    assert len(list(data.glob("*.png"))) >= 10

    model = tmp_path / "model"
    argv = ["finetune", str(tmp_path / "data"), "--out", str(model), "--keep-imagenet"]
    # In a process of its own, as a user runs it (torch imported into a process that already
    # holds MuJoCo's renderer crashed), with a feature cache of its own.
    env = {**os.environ, CACHE_ENV: str(tmp_path / "cache")}
    subprocess.run(
        [sys.executable, "-m", "lcfusion", *argv], check=True, capture_output=True, env=env
    )
    assert main([*demo, "--out", str(tmp_path / "run2"), "--model", str(model)]) == 0
    assert stops(tmp_path / "run2" / "report.json") == ["aruco-box"]
