"""DLT: exact recovery of P, K, R, t without noise; bounded errors with noise; typed errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.core.calibration_scenes import dlt_target

from lcfusion.core.calibration.dlt import (
    calibrate_dlt,
    decompose_projection_matrix,
    dlt_projection_matrix,
    project_with_matrix,
)
from lcfusion.core.types import Transform3D
from lcfusion.errors import CalibrationError

K_TRUE = np.array([[800.0, 1.5, 330.0], [0.0, 790.0, 245.0], [0.0, 0.0, 1.0]])
POSE = Transform3D.from_rpy(0.05, -0.08, 0.12, [0.1, -0.05, 0.3])


def _projection(K: np.ndarray, pose: Transform3D) -> np.ndarray:
    P = K @ np.c_[pose.rotation, pose.translation_m]
    return P / np.linalg.norm(P[2, :3])


def test_noise_free_dlt_recovers_p_k_r_t_exactly() -> None:
    X = dlt_target()
    P_true = _projection(K_TRUE, POSE)
    x = project_with_matrix(P_true, X)
    result = calibrate_dlt(X, x)
    np.testing.assert_allclose(result.P, P_true, atol=1e-6 * np.abs(P_true).max())
    np.testing.assert_allclose(result.K, K_TRUE, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(result.R, POSE.rotation, atol=1e-6)
    np.testing.assert_allclose(result.t, POSE.translation_m, atol=1e-6)
    assert result.rms_px < 1e-6
    assert result.n == len(X)


def test_linear_dlt_alone_is_exact_without_noise() -> None:
    X = dlt_target(12, seed=4)
    P_true = _projection(K_TRUE, POSE)
    P = dlt_projection_matrix(X, project_with_matrix(P_true, X))
    np.testing.assert_allclose(P, P_true, atol=1e-9)


def test_noisy_dlt_is_bounded_and_refinement_helps() -> None:
    X = dlt_target(80, seed=1)
    P_true = _projection(K_TRUE, POSE)
    rng = np.random.default_rng(2)
    x = project_with_matrix(P_true, X) + rng.normal(0.0, 0.5, (len(X), 2))
    result = calibrate_dlt(X, x)
    assert result.refined
    assert result.rms_px <= result.rms_linear_px
    # 2-D noise of 0.5 px per axis: per-point RMS ≈ 0.5·√2 ≈ 0.71 (minus the fitted dof).
    assert 0.55 < result.rms_px < 0.75
    assert abs(result.K[0, 0] / K_TRUE[0, 0] - 1) < 0.02
    assert abs(result.K[0, 2] - K_TRUE[0, 2]) < 15.0
    # the camera centre in the world, C = −Rᵀ·t
    centre_error = np.linalg.norm(-result.R.T @ result.t - POSE.inverse().translation_m)
    assert centre_error < 0.05


def test_without_refinement_reports_the_linear_solution() -> None:
    X = dlt_target(20)
    x = project_with_matrix(_projection(K_TRUE, POSE), X) + 0.3
    result = calibrate_dlt(X, x, refine=False)
    assert not result.refined
    assert result.rms_px == result.rms_linear_px


@settings(max_examples=30, deadline=None)
@given(
    f=st.floats(200.0, 2000.0),
    aspect=st.floats(0.9, 1.1),
    skew=st.floats(-2.0, 2.0),
    c=st.tuples(st.floats(100.0, 900.0), st.floats(100.0, 700.0)),
    rpy=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-3.1, 3.1)),
    t=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    scale=st.floats(-5.0, 5.0).filter(lambda s: abs(s) > 1e-3),
)
def test_decomposition_inverts_composition(
    f: float,
    aspect: float,
    skew: float,
    c: tuple[float, float],
    rpy: tuple[float, float, float],
    t: tuple[float, float, float],
    scale: float,
) -> None:
    K = np.array([[f, skew, c[0]], [0.0, f * aspect, c[1]], [0.0, 0.0, 1.0]])
    pose = Transform3D.from_rpy(*rpy, t)
    P = scale * K @ np.c_[pose.rotation, pose.translation_m]
    K2, R2, t2 = decompose_projection_matrix(P)
    np.testing.assert_allclose(K2, K, rtol=1e-8, atol=1e-7)
    np.testing.assert_allclose(R2, pose.rotation, atol=1e-9)
    np.testing.assert_allclose(t2, pose.translation_m, atol=1e-9)


def test_too_few_points_raise() -> None:
    X = dlt_target(5)
    with pytest.raises(CalibrationError, match=r"at least 6 correspondences .* got 5"):
        calibrate_dlt(X, np.zeros((5, 2)))


def test_coplanar_points_raise() -> None:
    X = dlt_target(20)
    X[:, 2] = 2.5
    with pytest.raises(CalibrationError, match="coplanar"):
        calibrate_dlt(X, project_with_matrix(_projection(K_TRUE, POSE), X))


def test_colinear_points_raise() -> None:
    s = np.linspace(0.0, 1.0, 10)[:, None]
    X = np.array([0.0, 0.0, 2.0]) + s * np.array([0.3, 0.1, 0.5])
    with pytest.raises(CalibrationError, match="colinear"):
        calibrate_dlt(X, np.zeros((10, 2)))


def test_nan_and_mismatched_inputs_raise() -> None:
    X = dlt_target(10)
    x = project_with_matrix(_projection(K_TRUE, POSE), X)
    x[3, 1] = np.nan
    with pytest.raises(CalibrationError, match=r"NaN/inf in correspondence\(s\) \[3\]"):
        calibrate_dlt(X, x)
    with pytest.raises(CalibrationError, match="as many pixels as world points"):
        calibrate_dlt(X, x[:8])
    with pytest.raises(CalibrationError, match=r"\(N, 3\) world points"):
        calibrate_dlt(X[:, :2], x)


def test_singular_projection_matrix_raises() -> None:
    P = np.zeros((3, 4))
    P[:, 3] = 1.0
    with pytest.raises(CalibrationError, match="singular"):
        decompose_projection_matrix(P)
