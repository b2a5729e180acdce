"""Extrinsic YAML: the laser→camera transform.

Optical form (default)::

    translation: [x, y, z]          # metres, in the camera optical frame
    rotation: [qx, qy, qz, qw]      # unit quaternion, ROS order
    # X_cam = R·X_laser + t, camera optical frame (Z forward, X right, Y down)

Thesis form (the reference thesis' equations 3.4–3.5, translation only)::

    convention: thesis
    translation: [0.0, 0.015, 0.591]

Optional keys: ``convention`` (``optical`` or ``thesis``, default ``optical``),
``source_frame`` / ``target_frame`` (frame names, default ``laser`` / ``camera``). Other keys
(e.g. ``rmse_px`` and ``n`` from ``lcfusion calibrate extrinsic --json``) are ignored, so that
command's JSON output is itself a valid extrinsic file. Floats are written with Python's
shortest round-tripping representation, so a save/load round trip is lossless.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from lcfusion.adapters.formats._io import load_yaml_mapping, write_text
from lcfusion.core.types import Extrinsic, ProjectionConvention, Transform3D
from lcfusion.errors import FormatError, TransformError, describe_validation_error

__all__ = ["ExtrinsicFile", "extrinsic_yaml", "load_extrinsic", "save_extrinsic"]


def _finite(name: str, values: tuple[float, ...]) -> tuple[float, ...]:
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{name} values must be finite, got {list(values)}")
    return values


class ExtrinsicFile(BaseModel):
    """The validated content of an extrinsic YAML file."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    translation: tuple[float, ...]
    rotation: tuple[float, ...] | None = None
    convention: ProjectionConvention = ProjectionConvention.OPTICAL
    source_frame: str = "laser"
    target_frame: str = "camera"

    @field_validator("translation")
    @classmethod
    def _translation_xyz(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if len(value) != 3:
            raise ValueError(f"translation must be [x, y, z] (3 values), got {list(value)}")
        return _finite("translation", value)

    @field_validator("rotation")
    @classmethod
    def _rotation_unit_quaternion(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is None:
            return None
        if len(value) != 4:
            raise ValueError(f"rotation must be [qx, qy, qz, qw] (4 values), got {list(value)}")
        _finite("rotation", value)
        norm = math.sqrt(sum(v * v for v in value))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(
                f"rotation must be a unit quaternion [qx, qy, qz, qw], got norm {norm:.6f}"
            )
        return value

    @model_validator(mode="after")
    def _rotation_matches_convention(self) -> ExtrinsicFile:
        if self.convention is ProjectionConvention.OPTICAL and self.rotation is None:
            raise ValueError("rotation [qx, qy, qz, qw] is required unless convention is 'thesis'")
        if self.convention is ProjectionConvention.THESIS and self.rotation is not None:
            x, y, z, _ = self.rotation
            if max(abs(x), abs(y), abs(z)) > 1e-9:
                raise ValueError(
                    "convention 'thesis' is translation-only; rotation must be absent or the "
                    f"identity, got {list(self.rotation)}"
                )
        return self

    def to_extrinsic(self) -> Extrinsic:
        """The :class:`Extrinsic` this file describes."""
        if self.convention is ProjectionConvention.THESIS:
            return Extrinsic(
                Transform3D(
                    np.eye(3), np.asarray(self.translation), self.source_frame, self.target_frame
                ),
                ProjectionConvention.THESIS,
            )
        assert self.rotation is not None  # guaranteed by _rotation_matches_convention
        transform = Transform3D.from_quaternion(
            self.rotation, self.translation, self.source_frame, self.target_frame
        )
        return Extrinsic(transform, ProjectionConvention.OPTICAL)


def load_extrinsic(path: str | Path) -> Extrinsic:
    """Load an extrinsic YAML (or JSON) file.

    Raises:
        FormatError: missing file, not YAML, missing or malformed key; the message names the
            file and the field.
    """
    file = Path(path)
    raw = load_yaml_mapping(file, "extrinsic", "a mapping with 'translation' and 'rotation'")
    try:
        content = ExtrinsicFile.model_validate(raw)
    except ValidationError as err:
        raise FormatError(f"extrinsic file {file}: {describe_validation_error(err)}") from err
    try:
        return content.to_extrinsic()
    except TransformError as err:
        raise FormatError(f"extrinsic file {file}: {err}") from err


def _yaml_scalar(text: str) -> str:
    return yaml.safe_dump(text, width=10_000).splitlines()[0]


def extrinsic_yaml(extrinsic: Extrinsic) -> str:
    """The extrinsic YAML text for ``extrinsic`` (see :func:`save_extrinsic`)."""
    transform = extrinsic.laser_to_camera
    translation = ", ".join(repr(float(v)) for v in transform.translation_m)
    lines = [f"convention: {extrinsic.convention.value}", f"translation: [{translation}]"]
    if extrinsic.convention is ProjectionConvention.OPTICAL:
        quaternion = ", ".join(repr(float(v)) for v in transform.as_quaternion())
        lines.insert(0, "# X_cam = R * X_laser + t; camera optical frame (z fwd, x right, y down)")
        lines.append(f"rotation: [{quaternion}]")
    else:
        lines.insert(0, "# thesis convention: translation-only camera frame (eqs. 3.4-3.5)")
    lines.append(f"source_frame: {_yaml_scalar(transform.source)}")
    lines.append(f"target_frame: {_yaml_scalar(transform.target)}")
    return "\n".join(lines) + "\n"


def save_extrinsic(extrinsic: Extrinsic, path: str | Path) -> Path:
    """Write ``extrinsic`` as YAML (optical: translation + quaternion; thesis: translation).

    Raises:
        FormatError: the file cannot be written.
    """
    file = Path(path)
    write_text(file, extrinsic_yaml(extrinsic), "extrinsic")
    return file
