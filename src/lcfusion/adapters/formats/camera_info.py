"""ROS ``camera_info`` YAML: the file ROS ``camera_calibration`` writes and
``camera_calibration_parsers`` reads.

Layout (every key required on reading, written in this order)::

    image_width: 640
    image_height: 480
    camera_name: narrow_stereo
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob        # or rational_polynomial, or equidistant (fisheye, k1..k4)
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [...]}
    projection_matrix: {rows: 3, cols: 4, data: [...]}

Floats are written with Python's shortest round-tripping representation, so
``load_camera_info(save_camera_info(camera))`` gives back ``camera`` bit for bit. The
``camera_name`` becomes :attr:`CameraModel.frame_id` on reading (and is written from it unless
``camera_name`` is given).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from lcfusion.adapters.formats._io import load_yaml_mapping, write_text
from lcfusion.core.geometry import CORNER_SCALE_RANGE, corner_distortion_scale
from lcfusion.core.types import CameraModel, DistortionModel, FloatArray
from lcfusion.errors import CameraModelError, FormatError, describe_validation_error

__all__ = [
    "CameraInfo",
    "Matrix",
    "camera_info_yaml",
    "load_camera_info",
    "read_camera_info",
    "save_camera_info",
]


class Matrix(BaseModel):
    """A ROS YAML matrix: ``{rows, cols, data}`` with ``data`` row-major, all finite."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    rows: int
    cols: int
    data: tuple[float, ...]

    @field_validator("data")
    @classmethod
    def _finite(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        bad = [v for v in value if not math.isfinite(v)]
        if bad:
            raise ValueError(f"values must be finite, got {bad}")
        return value

    @model_validator(mode="after")
    def _shape(self) -> Matrix:
        if self.rows < 0 or self.cols < 0 or len(self.data) != self.rows * self.cols:
            raise ValueError(
                f"rows={self.rows} x cols={self.cols} needs {self.rows * self.cols} values, "
                f"got {len(self.data)}"
            )
        return self

    def as_array(self) -> FloatArray:
        """The matrix as a (rows, cols) float64 array."""
        return np.asarray(self.data, dtype=np.float64).reshape(self.rows, self.cols)


class CameraInfo(BaseModel):
    """The validated content of a ``camera_info`` YAML file (every ROS key)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    image_width: int
    image_height: int
    camera_name: str
    camera_matrix: Matrix
    distortion_model: DistortionModel
    distortion_coefficients: Matrix
    rectification_matrix: Matrix
    projection_matrix: Matrix

    @model_validator(mode="after")
    def _shapes(self) -> CameraInfo:
        expected = {
            "camera_matrix": (3, 3),
            "rectification_matrix": (3, 3),
            "projection_matrix": (3, 4),
        }
        for name, shape in expected.items():
            matrix: Matrix = getattr(self, name)
            if (matrix.rows, matrix.cols) != shape:
                raise ValueError(
                    f"{name} must be {shape[0]}x{shape[1]}, got {matrix.rows}x{matrix.cols}"
                )
        dist = self.distortion_coefficients
        if dist.rows > 1 and dist.cols > 1:
            raise ValueError(
                f"distortion_coefficients must be a row or column, got {dist.rows}x{dist.cols}"
            )
        return self

    def to_camera_model(self) -> CameraModel:
        """The :class:`CameraModel` this file describes (``frame_id`` = ``camera_name``)."""
        return CameraModel(
            K=self.camera_matrix.as_array(),
            distortion=np.asarray(self.distortion_coefficients.data, dtype=np.float64),
            width_px=self.image_width,
            height_px=self.image_height,
            frame_id=self.camera_name,
            distortion_model=self.distortion_model,
        )


def read_camera_info(path: str | Path) -> CameraInfo:
    """Read and validate a ``camera_info`` YAML file, keeping every ROS field.

    Raises:
        FormatError: the file is missing, is not YAML, lacks a key or has a bad value; the
            message names the file and the field.
    """
    file = Path(path)
    raw = load_yaml_mapping(file, "camera_info", "a mapping of ROS camera_info keys")
    try:
        return CameraInfo.model_validate(raw)
    except ValidationError as err:
        raise FormatError(f"camera_info file {file}: {describe_validation_error(err)}") from err


def load_camera_info(path: str | Path) -> CameraModel:
    """Load a ROS ``camera_info`` YAML file as a :class:`CameraModel`.

    Raises:
        FormatError: malformed file (see :func:`read_camera_info`).
        CameraModelError: the values are well-formed but not a valid camera (e.g. fx ≤ 0, a
            plumb_bob model with 3 coefficients, a distortion no lens has: one scaling the
            image's corners outside :data:`~lcfusion.core.geometry.CORNER_SCALE_RANGE`); the
            message names the file.
    """
    info = read_camera_info(path)
    try:
        camera = info.to_camera_model()
    except CameraModelError as err:
        raise CameraModelError(f"camera_info file {path}: {err}") from err
    scale = corner_distortion_scale(camera)
    low, high = CORNER_SCALE_RANGE
    if not low <= scale <= high:
        raise CameraModelError(
            f"camera_info file {path}: distortion {camera.distortion.tolist()} scales the "
            f"image's corners by {scale:.3g}x (a real lens stays within {low}-{high}x): "
            "check the coefficients"
        )
    return camera


def _default_projection(camera: CameraModel) -> FloatArray:
    """The projection matrix ROS ``camera_calibration`` writes for a monocular camera.

    ROS uses the optimal new camera matrix with alpha = 0 (``getOptimalNewCameraMatrix``) or,
    for fisheye, ``estimateNewCameraMatrixForUndistortRectify`` with balance 0.
    """
    import cv2

    size = (camera.width_px, camera.height_px)
    projection = np.zeros((3, 4))
    if camera.distortion.size == 0 or not np.any(camera.distortion):
        projection[:, :3] = camera.K
    elif camera.distortion_model is DistortionModel.EQUIDISTANT:
        projection[:, :3] = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            camera.K, camera.distortion.reshape(4, 1), size, np.eye(3), balance=0.0
        )
    else:
        projection[:, :3] = cv2.getOptimalNewCameraMatrix(camera.K, camera.distortion, size, 0.0)[0]
    return projection


def _matrix_yaml(name: str, matrix: FloatArray) -> str:
    rows, cols = matrix.shape
    data = ", ".join(repr(float(v)) for v in matrix.reshape(-1))
    return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]\n"


def camera_info_yaml(
    camera: CameraModel,
    camera_name: str | None = None,
    rectification: FloatArray | Sequence[float] | None = None,
    projection: FloatArray | Sequence[float] | None = None,
) -> str:
    """The ``camera_info`` YAML text for ``camera`` (see :func:`save_camera_info`)."""
    name = camera.frame_id if camera_name is None else camera_name
    rect = np.eye(3) if rectification is None else np.asarray(rectification, dtype=np.float64)
    proj = _default_projection(camera) if projection is None else np.asarray(projection, float)
    if rect.size != 9 or proj.size != 12:
        raise CameraModelError(
            f"rectification needs 9 values and projection 12, got {rect.size} and {proj.size}"
        )
    if not (np.all(np.isfinite(rect)) and np.all(np.isfinite(proj))):
        raise CameraModelError("rectification and projection matrices must be finite")
    dist = camera.distortion.reshape(1, -1)
    return (
        f"image_width: {camera.width_px}\n"
        f"image_height: {camera.height_px}\n"
        f"camera_name: {yaml.safe_dump(name, default_style=None).splitlines()[0]}\n"
        + _matrix_yaml("camera_matrix", camera.K)
        + f"distortion_model: {camera.distortion_model.value}\n"
        + _matrix_yaml("distortion_coefficients", dist)
        + _matrix_yaml("rectification_matrix", rect.reshape(3, 3))
        + _matrix_yaml("projection_matrix", proj.reshape(3, 4))
    )


def save_camera_info(
    camera: CameraModel,
    path: str | Path,
    camera_name: str | None = None,
    rectification: FloatArray | Sequence[float] | None = None,
    projection: FloatArray | Sequence[float] | None = None,
) -> Path:
    """Write ``camera`` as a ROS ``camera_info`` YAML file and return its path.

    Args:
        camera: the camera to write.
        path: output file; parent directories are created.
        camera_name: the ``camera_name`` key (default: ``camera.frame_id``).
        rectification: 3×3 rectification matrix (default: identity, as for a monocular camera).
        projection: 3×4 projection matrix (default: what ROS ``camera_calibration`` writes for
            a monocular camera — the alpha = 0 optimal new camera matrix, zero translation).

    Raises:
        FormatError: the file cannot be written.
    """
    file = Path(path)
    text = camera_info_yaml(camera, camera_name, rectification, projection)
    write_text(file, text, "camera_info")
    return file
