"""One ``--model`` everywhere: a model directory runs through the classifier port.

Every command builds its classifier through ``bootstrap.build_classifier``; these tests run
``detect`` with a model directory end to end and the ROS node's settings through the same
factory. (``classify`` with a model directory: tests/e2e/test_classify_cli.py.)
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from tests.adapters.classifiers.test_model_dir import SPEC, colour_model_dir

from lcfusion.adapters.sim.synthetic_scene import Poster, make_scene
from lcfusion.app.bootstrap import build_classifier
from lcfusion.app.cli import main
from lcfusion.app.config import load_node_config


def detect_argv(tmp_path: Path, model: Path) -> list[str]:
    scene = make_scene([Poster(np.full((40, 40, 3), (255, 0, 0), np.uint8), 1.5, 0.0, 0.6, 0.6)])
    files = scene.save(tmp_path / "scene")
    return [
        "detect",
        "--scan", str(files.scan),
        "--image", str(files.image),
        "--camera", str(files.camera),
        "--extrinsic", str(files.extrinsic),
        "--out", str(tmp_path / "out"),
        "--model", str(model),
        "--backend", "onnx",
    ]  # fmt: skip


def test_detect_runs_a_model_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = colour_model_dir(tmp_path / "model", replace(SPEC, unknown_threshold=None))
    assert main([*detect_argv(tmp_path, model), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert [d["label"] for d in record["detections"]] == ["red"]


def test_detect_with_a_directory_without_metadata_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = colour_model_dir(tmp_path / "model")
    (model / "model.json").unlink()
    assert main(detect_argv(tmp_path, model)) == 2
    assert "has no model.json metadata" in capsys.readouterr().err


def test_the_ros_node_settings_take_a_model_directory(tmp_path: Path) -> None:
    model = colour_model_dir(tmp_path / "model")
    # As the node reads its private parameters (~detector/model/name).
    params = {"detector": {"model": {"name": str(model), "backend": "onnx"}}}
    settings = load_node_config(None, params)
    classifier = build_classifier(settings.detector.model)
    assert tuple(classifier.labels) == SPEC.labels
    assert classifier.classify([np.full((8, 8, 3), (0, 0, 255), np.uint8)], 1)[0].top1[0] == "blue"
