"""Core types: validation errors and Transform3D algebra."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcfusion.core.types import MAX_BEAMS, CameraModel, LaserScan, Transform3D
from lcfusion.errors import CameraModelError, ScanError, TransformError

angles = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
coords = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)


def _scan(**overrides: object) -> LaserScan:
    fields: dict[str, object] = {
        "stamp_s": 0.0,
        "frame_id": "laser",
        "angle_min_rad": -math.pi / 2,
        "angle_increment_rad": math.radians(0.5),
        "range_min_m": 0.0,
        "range_max_m": 80.0,
        "ranges_m": np.ones(361),
    }
    fields.update(overrides)
    return LaserScan(**fields)  # type: ignore[arg-type]


def test_lms200_scan_spans_180_degrees_in_361_beams() -> None:
    scan = _scan()
    assert scan.n_beams == 361
    assert scan.angle_max_rad == pytest.approx(math.pi / 2)
    assert scan.bearings_rad()[180] == pytest.approx(0.0)


def test_scan_arrays_are_read_only() -> None:
    scan = _scan()
    with pytest.raises(ValueError, match="read-only"):
        scan.ranges_m[0] = 3.0


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"angle_increment_rad": 0.0}, "angle_increment_rad must be non-zero"),
        ({"angle_min_rad": float("nan")}, "angle_min_rad must be finite"),
        ({"ranges_m": np.zeros(0)}, "at least one range"),
        ({"range_min_m": 2.0, "range_max_m": 1.0}, "range_min_m < range_max_m"),
        ({"intensities": np.ones(5)}, "intensities has 5 values but ranges_m has 361"),
    ],
)
def test_malformed_scans_raise_scan_error(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ScanError, match=message):
        _scan(**overrides)


def test_camera_model_rejects_non_finite_and_non_positive_intrinsics() -> None:
    with pytest.raises(CameraModelError, match="K must be finite"):
        CameraModel.from_intrinsics(float("nan"), 500, 320, 240, 640, 480)
    with pytest.raises(CameraModelError, match="focal lengths must be positive"):
        CameraModel.from_intrinsics(-1, 500, 320, 240, 640, 480)
    with pytest.raises(CameraModelError, match="image size must be positive"):
        CameraModel.from_intrinsics(500, 500, 320, 240, 0, 480)
    with pytest.raises(CameraModelError, match="plumb_bob distortion needs"):
        CameraModel.from_intrinsics(500, 500, 320, 240, 640, 480, distortion=[0.1, 0.2, 0.3])


def test_transform_rejects_non_rotation_matrix() -> None:
    with pytest.raises(TransformError, match="orthonormal"):
        Transform3D(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(TransformError, match="unit norm"):
        Transform3D.from_quaternion([0, 0, 0, 2], [0, 0, 0])


def test_rpy_yaw_quarter_turn_maps_x_to_y() -> None:
    t = Transform3D.from_rpy(0.0, 0.0, math.pi / 2, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(t.apply(np.array([[1.0, 0.0, 0.0]])), [[1.0, 1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(
        t.as_quaternion(), [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)]
    )


@settings(max_examples=200, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles, coords, coords, coords)
def test_compose_with_inverse_is_identity(
    roll: float, pitch: float, yaw: float, x: float, y: float, z: float
) -> None:
    t = Transform3D.from_rpy(roll, pitch, yaw, [x, y, z])
    identity = t.inverse().compose(t)
    np.testing.assert_allclose(identity.as_matrix(), np.eye(4), atol=1e-9)
    assert (identity.source, identity.target) == ("laser", "laser")


@settings(max_examples=200, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles, coords, coords, coords)
def test_quaternion_round_trip(
    roll: float, pitch: float, yaw: float, x: float, y: float, z: float
) -> None:
    t = Transform3D.from_rpy(roll, pitch, yaw, [x, y, z])
    again = Transform3D.from_quaternion(t.as_quaternion(), t.translation_m)
    np.testing.assert_allclose(again.rotation, t.rotation, atol=1e-9)


def test_compose_refuses_mismatched_frames() -> None:
    a = Transform3D.identity("laser", "base")
    b = Transform3D.identity("camera", "world")
    with pytest.raises(TransformError, match="cannot compose"):
        b.compose(a)


def test_a_scan_of_more_beams_than_any_laser_has_is_refused() -> None:
    LaserScan(0.0, "laser", 0.0, 1e-6, 0.0, 10.0, np.ones(MAX_BEAMS))
    with pytest.raises(ScanError, match=f"of {MAX_BEAMS + 1} beams is more than lcfusion takes"):
        LaserScan(0.0, "laser", 0.0, 1e-6, 0.0, 10.0, np.ones(MAX_BEAMS + 1))
