"""``bootstrap.evaluate_sim`` with a fake classifier: presets, scenario files, the output folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from tests.fakes import FakeClassifier
from tests.sim_support import require_rendering

from lcfusion.app.bootstrap import evaluate_sim
from lcfusion.app.evaluation import EvalSimOptions
from lcfusion.core.types import Prediction

HELD = {
    "name": "held_room",
    "room": {"x_min_m": -1.0, "x_max_m": 4.0, "y_min_m": -2.0, "y_max_m": 2.0},
    "camera": {"width_px": 160, "height_px": 120},
    "objects": [
        {
            "name": "box",
            "label": "espresso",
            "position_m": [2.0, 0.0],
            "geometry": {"shape": "box", "size_m": [0.5, 0.5, 0.5]},
            "texture": {"skimage": "coffee"},
        }
    ],
}


@pytest.fixture
def held_scenario(tmp_path: Path) -> Path:
    require_rendering()
    path = tmp_path / "held.yaml"
    path.write_text(yaml.safe_dump(HELD))
    return path


def espresso() -> FakeClassifier:
    return FakeClassifier(lambda _crop: Prediction((("espresso", 0.9), ("cup", 0.05))))


@pytest.mark.sim
def test_model_fills_presets_whose_settings_name_none(held_scenario: Path, tmp_path: Path) -> None:
    named = tmp_path / "named.yaml"
    named.write_text("model: {name: resnet18}\npipeline: {selection: all}\n")
    unnamed = tmp_path / "unnamed.yaml"
    unnamed.write_text("pipeline: {selection: all}\n")
    options = EvalSimOptions(
        scenarios=(str(held_scenario),),
        presets=("thesis",),
        configs=(named, unnamed),
        model="my_model.onnx",
    )
    result = evaluate_sim(options, classifier=espresso())
    models = {p.name: p.config.model.name for p in result.presets}
    assert models == {"thesis": "my_model.onnx", "named": "resnet18", "unnamed": "my_model.onnx"}
    assert list(result.metrics) == ["thesis", "named", "unnamed"]
    assert result.scenes == (("held_room", "held", 10),)
    assert result.metrics["unnamed"].recall == 1.0
    assert result.metrics["unnamed"].label_accuracy == 1.0


@pytest.mark.sim
def test_a_rerun_leaves_no_stale_scene_and_repeated_scenarios_stay_apart(
    held_scenario: Path, tmp_path: Path
) -> None:
    out = tmp_path / "eval"
    twice = EvalSimOptions(
        scenarios=(str(held_scenario), str(held_scenario)), presets=("lcfusion",), out_dir=out
    )
    evaluate_sim(twice, classifier=espresso())
    assert sorted(p.name for p in (out / "scenes").iterdir()) == ["held_room", "held_room_2"]
    once = EvalSimOptions(scenarios=(str(held_scenario),), presets=("lcfusion",), out_dir=out)
    result = evaluate_sim(once, classifier=espresso())
    assert [p.name for p in (out / "scenes").iterdir()] == ["held_room"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["command"] == once.command()
    assert metrics["presets"]["lcfusion"]["frames"] == result.metrics["lcfusion"].frames == 10
