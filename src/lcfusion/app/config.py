"""Settings files: pydantic models loaded from YAML, with errors that name the field.

A detector settings file (every key optional; shown with its defaults)::

    model:
      name: efficientnet_lite0     # or resnet18, an .onnx classifier, a model directory
      device: auto                 # auto | cpu | cuda
      backend: auto                # auto (OpenVINO, else ONNX Runtime, else torch) | torch
                                   # | onnx | openvino
      precision: auto              # auto (= f32) | f32 | bf16 (OpenVINO on a CPU with
                                   # native bf16: faster, changes some labels) | int8
                                   # (OpenVINO; quantised on first use; changes some labels)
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
      proposals: {mode: refined, heights: [1.0, 1.5, 2.0], height_unit: width, anchor: floor,
                  laser_height_m: 0.3}   # refined: report a box fitted to the object (the
                                         # label voted among these boxes); thesis: the voted box
      reuse: {enabled: false, max_motion_m: 0.05, max_age_s: 1.0}
    tracking:                      # detect-bag --tracks (lcfusion.core.tracking)
      gate_m: 0.5                  # largest predicted-to-measured distance matched, m
      birth_hits: 2                # matches in a row that confirm a track (its id then)
      death_misses: 5              # misses in a row a confirmed track survives
      accel_std_mps2: 1.0          # white-acceleration process noise
      position_std_m: 0.05         # measurement noise of a centroid
      initial_speed_std_mps: 1.0
      forgetting: 0.9              # vote factor per scored observation
      hysteresis: 1.0              # lead a new label needs over the current one (1: any)

:func:`load_config` reads any such model; other application settings (bag runs, missions)
reuse it with their own pydantic schema.

The live ROS node's settings (:class:`RosNodeConfig`; ``lcfusion ros detect|navigate
--params``, or the node's private ROS parameters with the same layout) come, in increasing
priority, from the defaults, a YAML file, the private ``~`` parameters and the command line::

    ros:                         # RosSettings
      topics: {scan: /scan, image: /camera/image_raw, camera_info: /camera/camera_info,
               odom: /RosAria/pose, cmd_vel: /RosAria/cmd_vel}
      slop_s: 0.05
      extrinsic_yaml: ""         # empty: the laser→camera transform comes from TF
    detector:                    # DetectorConfig
      model: {name: efficientnet_lite0}
      pipeline: {selection: closest, interest_labels: [], min_score: 0.0}
    navigation:                  # NavigationSettings (``ros navigate`` only)
      controller: {watchdog: {scan_timeout_s: 0.5}, limits: {max_linear_mps: 0.5}}
      interest: {labels: [espresso], max_distance_m: 1.5, dwell_s: 10.0}
      timeout_s: 300.0
      out_dir: ""                # when set: stop captures (PNG) and trajectory.csv go here
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lcfusion.app.mission import InterestConfig, MissionConfig
from lcfusion.app.pipeline import PipelineConfig
from lcfusion.core.navigation import ControllerConfig
from lcfusion.core.sync import SyncConfig
from lcfusion.core.tracking import TrackerConfig
from lcfusion.core.types import Pose2D
from lcfusion.errors import ConfigError, describe_validation_error, describe_yaml_error

__all__ = [
    "DetectorConfig",
    "ModelConfig",
    "NavigationSettings",
    "RosNodeConfig",
    "RosSettings",
    "RosTopics",
    "detector_config_with_overrides",
    "load_config",
    "load_detector_config",
    "load_node_config",
    "merge_node_config",
    "parse_config",
]

SchemaT = TypeVar("SchemaT", bound=BaseModel)


class ModelConfig(BaseModel):
    """Which classifier to build and where it runs (see ``load_classifier``).

    Attributes:
        name: ``"efficientnet_lite0"``, ``"resnet18"``, a path to an ``.onnx`` file or a
            model directory (``lcfusion finetune``: ``model.onnx`` + ``model.json``).
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        backend: ``"auto"`` (OpenVINO when installed and the device is not CUDA, else ONNX
            Runtime, else torch), ``"torch"``, ``"onnx"`` (ONNX Runtime) or ``"openvino"``.
        precision: ``"auto"`` (f32), ``"f32"`` or ``"bf16"`` (OpenVINO on a CPU with native
            bf16 only: ≈ 2.2× faster and changes some labels, measured in
            ``docs/performance.md``, "OpenVINO / bf16") or ``"int8"`` (OpenVINO, a built-in
            model quantised on first use, :mod:`lcfusion.app.int8_model`; faster, changes
            some labels: ``docs/performance.md``, "Int8").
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
    precision: Literal["auto", "f32", "bf16", "int8"] = "auto"
    threads: int | None = Field(default=None, ge=1)
    weights: Path | None = None
    input_size: int | None = Field(default=None, ge=32)


class DetectorConfig(BaseModel):
    """A detector: the classifier, the pipeline settings, and its tracker's settings."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: ModelConfig = ModelConfig()
    pipeline: PipelineConfig = PipelineConfig()
    tracking: TrackerConfig = TrackerConfig()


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
        raise ConfigError(
            f"config file {file} is not valid YAML: {describe_yaml_error(err)}"
        ) from err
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


# --- the live ROS node ------------------------------------------------------------------------


class RosTopics(BaseModel):
    """Topic names the node uses (defaults fit a Pioneer 3-DX with RosAria)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scan: str = "/scan"
    image: str = "/camera/image_raw"
    camera_info: str = "/camera/camera_info"
    odom: str = "/RosAria/pose"
    cmd_vel: str = "/RosAria/cmd_vel"
    detections: str = "~detections"
    markers: str = "~markers"
    annotated_image: str = "~image_annotated"


class RosSettings(BaseModel):
    """Everything ROS-specific the node needs.

    Attributes:
        topics: topic names.
        image_transport: ``raw`` (``sensor_msgs/Image``) or ``compressed``
            (``sensor_msgs/CompressedImage``); ``auto`` picks compressed when the image topic
            ends in ``/compressed``.
        slop_s: scan/image pairing tolerance, seconds (core sync).
        image_offset_s: offset added to image stamps to bring them onto the scan clock, seconds.
        max_delay_s: tolerated out-of-order arrival, seconds (core sync).
        laser_frame: the laser's TF frame (``""``: the scan's ``header.frame_id``).
        camera_frame: the camera optical TF frame (``""``: the camera_info ``header.frame_id``).
        extrinsic_yaml: path of an extrinsic YAML; empty means look the transform up in TF.
        wait_timeout_s: give up (exit 2) when the first camera_info or the TF transform has
            not come after this long, seconds; ``0`` (default): wait until they come, as ROS
            nodes do, with a warning on the ROS log every ``wait_warn_s``.
        wait_warn_s: the interval of those warnings while waiting, seconds.
        frame_timeout_s: how long the source waits for a new scan before it hands back the
            newest (stale) one, so the mission's watchdog can stop the robot, seconds.
        command_timeout_s: the robot base publishes zero velocity when no command was sent
            for this long, seconds (a second watchdog, in case the loop itself stalls).
        annotate: publish the annotated image.
        tracks: track the clusters (:mod:`lcfusion.app.tracking`, settings in
            ``detector.tracking``): records carry the tracks, each detection its
            ``track_id``, the markers each track's id, label and velocity; in the odometry
            frame when odometry comes, the mission stops once per track.
        base_frame: the robot base's TF frame (the odometry's child frame), where the
            laser's mount is looked up for tracks in the odometry frame.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    topics: RosTopics = RosTopics()
    image_transport: Literal["auto", "raw", "compressed"] = "auto"
    slop_s: float = Field(0.05, gt=0.0)
    image_offset_s: float = 0.0
    max_delay_s: float = Field(0.0, ge=0.0)
    laser_frame: str = ""
    camera_frame: str = ""
    extrinsic_yaml: str = ""
    wait_timeout_s: float = Field(0.0, ge=0.0)
    wait_warn_s: float = Field(5.0, gt=0.0)
    frame_timeout_s: float = Field(0.1, gt=0.0)
    command_timeout_s: float = Field(0.5, gt=0.0)
    annotate: bool = True
    tracks: bool = True
    base_frame: str = "base_link"

    def sync_config(self) -> SyncConfig:
        """The core synchroniser's configuration."""
        return SyncConfig(
            slop_s=self.slop_s, offset_s=self.image_offset_s, max_delay_s=self.max_delay_s
        )

    def compressed(self) -> bool:
        """Whether the image topic carries ``sensor_msgs/CompressedImage``."""
        if self.image_transport == "auto":
            return self.topics.image.rstrip("/").endswith("/compressed")
        return self.image_transport == "compressed"


class NavigationSettings(BaseModel):
    """The mission settings of ``ros navigate`` (the goal comes from the command line).

    Attributes:
        controller: navigation controller parameters (watchdog, limits, gains …).
        interest: which detections stop the robot, and for how long.
        timeout_s: give up after this long, seconds (ROS time).
        out_dir: folder for stop captures (``stop_<n>.png``) and ``trajectory.csv``; empty:
            write nothing (the captures are still published on ``~image_annotated``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    controller: ControllerConfig = ControllerConfig()
    interest: InterestConfig = InterestConfig()
    timeout_s: float = Field(default=300.0, gt=0.0)
    out_dir: str = ""

    def mission(self, goal: Pose2D) -> MissionConfig:
        """The mission to ``goal`` (world/odometry frame)."""
        return MissionConfig(
            goal=(goal.x_m, goal.y_m, goal.theta_rad),
            controller=self.controller,
            interest=self.interest,
            timeout_s=self.timeout_s,
        )


class RosNodeConfig(BaseModel):
    """All settings of the live node (see the module docstring for the layout)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    ros: RosSettings = RosSettings()
    detector: DetectorConfig = DetectorConfig()
    navigation: NavigationSettings = NavigationSettings()


def _merge(base: Mapping[str, object], override: Mapping[str, object]) -> dict[str, object]:
    """``base`` with ``override`` applied key for key, nested mappings merged recursively."""
    merged = dict(base)
    for key, value in override.items():
        current = merged.get(key)
        if isinstance(current, Mapping) and isinstance(value, Mapping):
            merged[key] = _merge(current, value)
        else:
            merged[key] = value
    return merged


def load_node_config(
    path: str | Path | None, params: Mapping[str, object] | None = None
) -> RosNodeConfig:
    """Defaults, overridden by the YAML file at ``path`` (if any), overridden by ``params``
    (the node's private ROS parameters, nested).

    Raises:
        ConfigError: unreadable YAML or an invalid setting (the message names its source).
    """
    config = load_config(path, RosNodeConfig) if path is not None else RosNodeConfig()
    if not params:
        return config
    return merge_node_config(config, params, "the node's private ROS parameters")


def merge_node_config(
    config: RosNodeConfig, overrides: Mapping[str, object], source: str = "the command-line options"
) -> RosNodeConfig:
    """``config`` with the (nested, partial) ``overrides`` applied; ``source`` names them.

    Raises:
        ConfigError: an override is invalid (the message names ``source`` and the field).
    """
    merged = _merge(config.model_dump(mode="json"), overrides)
    return parse_config(merged, RosNodeConfig, source)
