"""Detector settings files and the composition root."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.fakes import FakeClassifier

from lcfusion.app.bootstrap import build_classifier, build_pipeline
from lcfusion.app.config import DetectorConfig, ModelConfig, load_config, load_detector_config
from lcfusion.core.clustering import SelectionMode
from lcfusion.core.types import CameraModel, Extrinsic, Prediction
from lcfusion.core.voting import VotingScheme
from lcfusion.errors import ClassifierError, ConfigError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "detector.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_settings_file_sets_model_and_pipeline(tmp_path: Path) -> None:
    config = load_detector_config(
        write(
            tmp_path,
            "model: {name: resnet18, device: cpu, threads: 2}\n"
            "pipeline:\n  selection: all\n  voting: simple\n  top_k: 3\n"
            "  interest_labels: [espresso]\n  min_score: 0.5\n"
            "  clustering: {eps_m: 0.2}\n  proposals: {heights: [0.5, 1.0], height_unit: m}\n",
        )
    )
    assert config.model == ModelConfig(name="resnet18", device="cpu", threads=2)
    pipeline = config.pipeline
    assert (pipeline.selection, pipeline.voting) == (SelectionMode.ALL, VotingScheme.SIMPLE)
    assert (pipeline.top_k, pipeline.interest_labels, pipeline.min_score) == (3, ("espresso",), 0.5)
    assert pipeline.clustering.eps_m == 0.2
    assert pipeline.proposals.heights == (0.5, 1.0)


def test_empty_settings_file_gives_the_defaults(tmp_path: Path) -> None:
    assert load_detector_config(write(tmp_path, "")) == DetectorConfig()


def test_invalid_value_is_a_config_error_naming_the_field_and_value(tmp_path: Path) -> None:
    path = write(tmp_path, "pipeline:\n  top_k: 0\n")
    with pytest.raises(ConfigError, match=r"field 'pipeline\.top_k'.*got 0") as info:
        load_detector_config(path)
    assert str(path) in str(info.value)


def test_unknown_key_is_a_config_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"field 'pipeline\.clustering\.epsilon'"):
        load_detector_config(write(tmp_path, "pipeline:\n  clustering: {epsilon: 0.1}\n"))


def test_bad_choice_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"field 'pipeline\.voting'.*'majority'"):
        load_detector_config(write(tmp_path, "pipeline: {voting: majority}\n"))
    with pytest.raises(ConfigError, match=r"field 'model\.precision'.*'fp16'"):
        load_detector_config(write(tmp_path, "model: {precision: fp16}\n"))


def test_backend_and_precision_are_settings(tmp_path: Path) -> None:
    config = load_detector_config(write(tmp_path, "model: {backend: openvino, precision: bf16}\n"))
    assert (config.model.backend, config.model.precision) == ("openvino", "bf16")
    assert (ModelConfig().backend, ModelConfig().precision) == ("auto", "auto")


def test_build_classifier_passes_the_precision_on() -> None:
    with pytest.raises(ClassifierError, match=r"'bf16' needs the OpenVINO backend"):
        build_classifier(ModelConfig(backend="torch", precision="bf16"))


def test_malformed_yaml_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_detector_config(write(tmp_path, "pipeline: [unclosed\n"))


def test_non_mapping_yaml_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="must hold a mapping"):
        load_detector_config(write(tmp_path, "- a\n- b\n"))


def test_missing_settings_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_detector_config(tmp_path / "absent.yaml")


def test_build_pipeline_uses_the_given_classifier_and_settings() -> None:
    camera = CameraModel.from_intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    fake = FakeClassifier([Prediction((("a", 1.0),))])
    config = DetectorConfig.model_validate({"pipeline": {"selection": "all"}})
    pipeline = build_pipeline(camera, Extrinsic.thesis(), config, classifier=fake)
    assert pipeline.classifier is fake
    assert pipeline.config.selection is SelectionMode.ALL


def test_build_classifier_rejects_an_unknown_model() -> None:
    with pytest.raises(ClassifierError, match="unknown model 'alexnet'"):
        build_classifier(ModelConfig(name="alexnet"))


def test_a_yaml_syntax_error_is_one_line_naming_the_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("model:\n  name: x\npipeline: [1, 2\n", encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        load_config(path, DetectorConfig)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(f"config file {path} is not valid YAML: line 4, column 1: ")
