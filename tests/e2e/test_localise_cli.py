"""``lcfusion localise`` end to end: a scan file in, clusters (and boxes) out."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lcfusion.adapters.sim.synthetic_scene import Poster, make_scene
from lcfusion.app.cli import main


def _scene_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    photo = np.full((64, 64, 3), 200, dtype=np.uint8)
    scene = make_scene(
        [
            Poster(photo, 1.5, math.radians(5.0), 0.4, 0.6),
            Poster(photo, 3.0, math.radians(-20.0), 0.6, 0.6),
        ]
    )
    files = scene.save(tmp_path)
    return files.scan, files.camera, files.extrinsic


def test_localise_prints_clusters_nearest_first_as_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scan, _, _ = _scene_files(tmp_path)
    assert main(["localise", "--scan", str(scan), "--json"]) == 0
    clusters = json.loads(capsys.readouterr().out)["clusters"]
    assert len(clusters) == 2
    assert clusters[0]["nearest_m"] == pytest.approx(1.5, abs=0.01)
    assert clusters[1]["nearest_m"] == pytest.approx(3.0, abs=0.02)
    assert clusters[0]["width_m"] == pytest.approx(0.4, abs=0.03)
    assert all(c["pixel_span_u"] is None for c in clusters)


def test_localise_with_calibration_proposes_three_boxes_for_the_closest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scan, camera, extrinsic = _scene_files(tmp_path)
    plot = tmp_path / "clusters.png"
    argv = ["localise", "--scan", str(scan), "--camera", str(camera), "--extrinsic", str(extrinsic)]
    assert main([*argv, "--json", "--plot", str(plot)]) == 0
    near, far = json.loads(capsys.readouterr().out)["clusters"]
    assert len(near["proposals"]) == 3
    assert "proposals" not in far
    assert plot.stat().st_size > 0
    assert main([*argv, "--all", "--json"]) == 0
    assert all(len(c["proposals"]) == 3 for c in json.loads(capsys.readouterr().out)["clusters"])


def test_localise_rejects_impossible_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scan, camera, _ = _scene_files(tmp_path)
    assert main(["localise", "--scan", str(scan), "--eps", "-1"]) == 2
    assert "eps_m" in capsys.readouterr().err
    assert main(["localise", "--scan", str(scan), "--camera", str(camera)]) == 2
    assert "--camera and --extrinsic go together" in capsys.readouterr().err
    assert main(["localise", "--scan", str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err


def test_localise_prints_the_same_clusters_with_either_engine(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("numba", reason="the numba engine needs the [numba] extra")
    scan, camera, extrinsic = _scene_files(tmp_path)
    argv = ["localise", "--scan", str(scan), "--camera", str(camera), "--extrinsic", str(extrinsic)]
    outputs = []
    for engine in ("numpy", "numba"):
        assert main([*argv, "--all", "--json", "--engine", engine]) == 0
        outputs.append(json.loads(capsys.readouterr().out))
    assert outputs[0] == outputs[1]
    assert len(outputs[0]["clusters"]) == 2
