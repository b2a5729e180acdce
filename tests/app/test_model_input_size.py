"""``model.input_size``: a smaller network input for a built-in model, explicitly chosen."""

from __future__ import annotations

import pytest

from lcfusion.adapters.classifiers.catalog import efficientnet_lite0_spec
from lcfusion.app.bootstrap import model_preprocessing
from lcfusion.app.config import ModelConfig
from lcfusion.errors import ConfigError


def test_default_keeps_the_models_own_preprocessing() -> None:
    assert ModelConfig().input_size is None
    assert model_preprocessing(ModelConfig()) is None


def test_input_size_scales_the_short_side_and_keeps_the_rest_of_the_policy() -> None:
    default = efficientnet_lite0_spec().preprocessing
    chosen = model_preprocessing(ModelConfig(input_size=160))
    assert chosen is not None
    assert (chosen.input_size, chosen.resize_size) == (160, 183)  # 160 · 256 / 224 = 182.9
    assert (chosen.resize, chosen.mean, chosen.std, chosen.interpolation) == (
        default.resize,
        default.mean,
        default.std,
        default.interpolation,
    )


def test_input_size_of_an_onnx_file_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="built-in models"):
        model_preprocessing(ModelConfig(name="my_model.onnx", input_size=160))


def test_input_size_is_read_from_a_settings_mapping() -> None:
    assert ModelConfig.model_validate({"input_size": 192}).input_size == 192
    with pytest.raises(ValueError, match="input_size"):
        ModelConfig.model_validate({"input_size": 8})
