"""Settings files: pydantic models loaded from YAML, with errors that name the field.

A detector settings file (every key optional; shown with its defaults)::

    model:
      name: efficientnet_lite0     # or resnet18, or a path to an .onnx classifier
      device: auto                 # auto | cpu | cuda
      backend: auto                # auto (OpenVINO, else ONNX Runtime, else torch) | torch
                                   # | onnx | openvino
      precision: auto              # auto (= f32) | f32 | bf16 (OpenVINO on a CPU with
                                   # native bf16: faster, changes some labels)
      threads: null                # inference threads (null: the backend's default)
      weights: null                # a state-dict file replacing the built-in weights
      input_size: null             # network input side, px (null: the model's, 224)
    pipeline:
      selection: closest           # closest | all
      voting: cumulative           # cumulative | simple
      top_k: 5
      interest_labels: []          # e.g. [espresso, coffee mug]; empty keeps every label
      min_score: 0.0
      scan_z_m: 0.0
      clustering: {eps_m: 0.1, min_samples: 3, features: thesis}
      proposals: {heights: [1.0, 1.5, 2.0], height_unit: width, anchor: floor,
                  laser_height_m: 0.3}
      reuse: {enabled: false, max_motion_m: 0.05, max_age_s: 1.0}

:func:`load_config` reads any such model; other application settings (bag runs, missions)
reuse it with their own pydantic schema.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lcfusion.app.pipeline import PipelineConfig
from lcfusion.errors import ConfigError

__all__ = [
    "DetectorConfig",
    "ModelConfig",
    "describe_validation_error",
    "detector_config_with_overrides",
    "load_config",
    "load_detector_config",
    "parse_config",
]

SchemaT = TypeVar("SchemaT", bound=BaseModel)


class ModelConfig(BaseModel):
    """Which classifier to build and where it runs (see ``load_classifier``).

    Attributes:
        name: ``"efficientnet_lite0"``, ``"resnet18"`` or a path to an ``.onnx`` file.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        backend: ``"auto"`` (OpenVINO when installed and the device is not CUDA, else ONNX
            Runtime, else torch), ``"torch"``, ``"onnx"`` (ONNX Runtime) or ``"openvino"``.
        precision: ``"auto"`` (f32), ``"f32"`` or ``"bf16"`` (OpenVINO on a CPU with native
            bf16 only: ≈ 2.2× faster and changes some labels, measured in
            ``docs/performance.md``, "OpenVINO / bf16").
        threads: inference threads, or ``None`` for the backend's default.
        weights: a state-dict file replacing a built-in model's weights, or ``None``.
        input_size: side of the square network input, pixels, replacing a built-in model's
            (224); the short side before the centre crop scales with it (256/224). Smaller
            is faster and changes predictions: measured in ``docs/performance.md`` (e.g. 160
            for the all-objects mode). ``None`` keeps the model's.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = "efficientnet_lite0"
    device: Literal["auto", "cpu", "cuda"] = "auto"
    backend: Literal["auto", "torch", "onnx", "openvino"] = "auto"
    precision: Literal["auto", "f32", "bf16"] = "auto"
    threads: int | None = Field(default=None, ge=1)
    weights: Path | None = None
    input_size: int | None = Field(default=None, ge=32)


class DetectorConfig(BaseModel):
    """A detector: the classifier and the pipeline settings."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: ModelConfig = ModelConfig()
    pipeline: PipelineConfig = PipelineConfig()


def describe_validation_error(err: ValidationError) -> str:
    """``field 'a.b': message (got value)`` for every problem pydantic found, joined by ``;``."""
    parts = []
    for item in err.errors():
        where = ".".join(str(part) for part in item["loc"]) or "<root>"
        got = f" (got {item['input']!r})" if "input" in item and item["type"] != "missing" else ""
        parts.append(f"field '{where}': {item['msg']}{got}")
    return "; ".join(parts)


def parse_config(data: Mapping[str, object], schema: type[SchemaT], source: str) -> SchemaT:
    """Validate a mapping against ``schema``; ``source`` names it in the error message.

    Raises:
        ConfigError: naming ``source`` and every offending field with its value.
    """
    try:
        return schema.model_validate(dict(data))
    except ValidationError as err:
        raise ConfigError(f"{source}: {describe_validation_error(err)}") from err


def load_config(path: str | Path, schema: type[SchemaT]) -> SchemaT:
    """Load a YAML settings file into ``schema`` (an empty file gives the defaults).

    Raises:
        ConfigError: missing or unreadable file, invalid YAML, not a mapping, or an invalid
            field (the message names the file and the field).
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"cannot read config file {file}: {err.strerror}") from err
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {file} is not valid YAML: {err}") from err
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(
            f"config file {file} must hold a mapping of settings, got {type(raw).__name__}"
        )
    return parse_config(raw, schema, f"config file {file}")


def load_detector_config(path: str | Path) -> DetectorConfig:
    """Load a detector settings file (see the module docstring for its keys)."""
    return load_config(path, DetectorConfig)


def detector_config_with_overrides(
    path: str | Path | None,
    model: Mapping[str, object | None] | None = None,
    pipeline: Mapping[str, object | None] | None = None,
    source: str = "command-line options",
) -> DetectorConfig:
    """A settings file (or the defaults), then every override that is not ``None``.

    ``model`` and ``pipeline`` map :class:`ModelConfig` / ``PipelineConfig`` field names to
    values; ``None`` means "not given", so a file's setting stays. This is how the CLI commands
    (``detect``, ``detect-bag``) layer their options over ``--config``.

    Raises:
        ConfigError: the file is unreadable or a merged value is invalid (the field is named).
    """
    base = load_detector_config(path) if path is not None else DetectorConfig()
    data = base.model_dump()
    data["model"].update({k: v for k, v in (model or {}).items() if v is not None})
    data["pipeline"].update({k: v for k, v in (pipeline or {}).items() if v is not None})
    return parse_config(data, DetectorConfig, source)
