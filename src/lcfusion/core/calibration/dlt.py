"""The direct linear transformation (DLT): a 3×4 projection matrix from 3D↔2D points.

P maps homogeneous world points to homogeneous pixels, ``s·[u, v, 1]ᵀ = P·[X, Y, Z, 1]ᵀ``,
and has 11 degrees of freedom (12 entries up to scale) — the thesis' 11 DLT parameters.

1. **Normalised DLT** (Hartley & Zisserman, *Multiple View Geometry*, alg. 7.1): translate and
   scale the points so their centroid is the origin and their mean distance is √3 (3D) and
   √2 (2D), solve ``A·p = 0`` by SVD (two rows per correspondence), and undo the scaling.
2. **RQ decomposition** of the left 3×3 block: ``P = K·[R | t]`` with K upper triangular
   (positive diagonal, K[2, 2] = 1) and R a rotation (HZ §6.2.4).
3. **Levenberg–Marquardt** over the 11 parameters (fx, fy, skew, cx, cy, rotation vector,
   translation), minimising the pixel reprojection error.

Pure numpy/scipy. World units are whatever the 3D points are in (metres in lcfusion); R and t
map world points into the camera optical frame, K is in pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import rq
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lcfusion.core.types import FloatArray
from lcfusion.errors import CalibrationError

__all__ = [
    "DltResult",
    "calibrate_dlt",
    "decompose_projection_matrix",
    "dlt_projection_matrix",
    "project_with_matrix",
]

#: The fewest correspondences that determine the 11 parameters (2 equations each).
MIN_POINTS = 6
#: Relative singular value below which the 3D points count as coplanar or colinear.
DEGENERATE_RATIO = 1e-6


def _as_correspondences(
    points_world: FloatArray, pixels: FloatArray
) -> tuple[FloatArray, FloatArray]:
    X = np.asarray(points_world, dtype=np.float64)
    x = np.asarray(pixels, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or x.ndim != 2 or x.shape[1] != 2:
        raise CalibrationError(
            f"DLT needs (N, 3) world points and (N, 2) pixels, got {X.shape} and {x.shape}"
        )
    if X.shape[0] != x.shape[0]:
        raise CalibrationError(
            f"DLT needs as many pixels as world points, got {x.shape[0]} and {X.shape[0]}"
        )
    if X.shape[0] < MIN_POINTS:
        raise CalibrationError(
            f"DLT needs at least {MIN_POINTS} correspondences for its 11 parameters, "
            f"got {X.shape[0]}"
        )
    bad = ~(np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(x), axis=1))
    if bad.any():
        raise CalibrationError(
            f"DLT input has NaN/inf in correspondence(s) {np.flatnonzero(bad).tolist()}"
        )
    spread = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if spread[2] <= DEGENERATE_RATIO * spread[0]:
        kind = "colinear" if spread[1] <= DEGENERATE_RATIO * spread[0] else "coplanar"
        raise CalibrationError(
            f"DLT needs 3D points spread in all three dimensions, but they are {kind} "
            f"(singular values {np.round(spread, 9).tolist()}); a planar target determines only "
            "a homography — use calibrate_camera or PnP instead"
        )
    return X, x


def _normaliser(points: FloatArray) -> FloatArray:
    """Similarity T with T·[p, 1] centred at 0 and mean distance √dim (Hartley)."""
    dim = points.shape[1]
    centre = points.mean(axis=0)
    mean_dist = float(np.mean(np.linalg.norm(points - centre, axis=1)))
    scale = math.sqrt(dim) / mean_dist
    T = np.eye(dim + 1)
    T[:dim, :dim] *= scale
    T[:dim, dim] = -scale * centre
    return T


def dlt_projection_matrix(points_world: FloatArray, pixels: FloatArray) -> FloatArray:
    """The normalised-DLT estimate of P (3×4, scaled so that ‖P[2, :3]‖ = 1).

    Raises:
        CalibrationError: fewer than 6 correspondences, NaN/inf, mismatched lengths,
            coplanar or colinear 3D points, or a rank-deficient system.
    """
    X, x = _as_correspondences(points_world, pixels)
    T3, T2 = _normaliser(X), _normaliser(x)
    Xn = np.c_[X, np.ones(len(X))] @ T3.T
    xn = (np.c_[x, np.ones(len(x))] @ T2.T)[:, :2]
    n = len(X)
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -xn[:, [0]] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -xn[:, [1]] * Xn
    _, s, vt = np.linalg.svd(A)
    if s[-2] <= 1e-10 * s[0]:
        raise CalibrationError(
            "DLT system is rank-deficient (more than one solution): the correspondences do not "
            f"constrain all 11 parameters (two smallest singular values {s[-2]:.3g}, {s[-1]:.3g})"
        )
    Pn = vt[-1].reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    P = P / np.linalg.norm(P[2, :3])
    # Fix the overall sign so that the points lie in front of the camera (positive depth).
    depth = np.c_[X, np.ones(n)] @ P[2]
    result: FloatArray = P if np.median(depth) > 0 else -P
    return result


def decompose_projection_matrix(P: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Split P = λ·K·[R | t] into K (upper triangular, positive diagonal, K[2,2] = 1), a
    rotation R (det +1) and t (HZ §6.2.4, RQ decomposition of P[:, :3]).

    The sign of P is chosen so that det(R) = +1; the points a P from
    :func:`dlt_projection_matrix` was estimated from then have positive depth.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape != (3, 4) or not np.all(np.isfinite(P)):
        raise CalibrationError(f"a projection matrix must be a finite 3x4 array, got {P.shape}")
    M = P[:, :3]
    if abs(np.linalg.det(M)) <= 1e-12 * np.linalg.norm(M) ** 3:
        raise CalibrationError(
            "projection matrix has a singular left 3x3 block (camera at infinity)"
        )
    if np.linalg.det(M) < 0:
        P = -P
        M = P[:, :3]
    K, R = rq(M)
    signs = np.diag(np.sign(np.diag(K)))
    K = K @ signs
    R = signs @ R
    t = np.linalg.solve(K, P[:, 3])
    scale = K[2, 2]
    K = K / scale
    return K, R, t


def project_with_matrix(P: FloatArray, points_world: FloatArray) -> FloatArray:
    """(N, 2) pixels of (N, 3) world points under the projection matrix P."""
    X = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    h = np.c_[X, np.ones(len(X))] @ np.asarray(P, dtype=np.float64).T
    result: FloatArray = h[:, :2] / h[:, 2:3]
    return result


def _compose(params: FloatArray) -> FloatArray:
    fx, fy, skew, cx, cy = params[:5]
    K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    R = Rotation.from_rotvec(params[5:8]).as_matrix()
    P: FloatArray = K @ np.c_[R, params[8:11]]
    return P


@dataclass(frozen=True, eq=False)
class DltResult:
    """A DLT calibration.

    Attributes:
        P: (3, 4) projection matrix (refined when ``refined``), ‖P[2, :3]‖ = 1.
        K: (3, 3) intrinsics [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], pixels.
        R: (3, 3) rotation world → camera optical frame.
        t: (3,) translation world → camera optical frame, world units.
        rms_px: RMS reprojection error of ``P``, pixels.
        rms_linear_px: RMS reprojection error of the linear (normalised DLT) estimate, pixels.
        residuals_px: (N, 2) reprojection residuals of ``P`` (projected − measured), pixels.
        refined: whether Levenberg–Marquardt refinement was run.
    """

    P: FloatArray
    K: FloatArray
    R: FloatArray
    t: FloatArray
    rms_px: float
    rms_linear_px: float
    residuals_px: FloatArray
    refined: bool

    @property
    def n(self) -> int:
        """Number of correspondences."""
        return int(self.residuals_px.shape[0])


def _rms(residuals: FloatArray) -> float:
    return float(math.sqrt(np.mean(np.sum(residuals**2, axis=1))))


def calibrate_dlt(points_world: FloatArray, pixels: FloatArray, refine: bool = True) -> DltResult:
    """Estimate P from ≥ 6 non-coplanar 3D↔2D correspondences: normalised DLT, RQ
    decomposition, then (``refine``) Levenberg–Marquardt over the 11 parameters.

    Args:
        points_world: (N, 3) world points (e.g. metres).
        pixels: (N, 2) their measured pixels (u, v).
        refine: run the non-linear refinement (default).

    Raises:
        CalibrationError: see :func:`dlt_projection_matrix`.
    """
    X, x = _as_correspondences(points_world, pixels)
    P_lin = dlt_projection_matrix(X, x)
    K, R, t = decompose_projection_matrix(P_lin)
    linear_residuals = project_with_matrix(P_lin, X) - x
    rms_linear = _rms(linear_residuals)
    if not refine:
        return DltResult(P_lin, K, R, t, rms_linear, rms_linear, linear_residuals, False)
    start = np.concatenate(
        [[K[0, 0], K[1, 1], K[0, 1], K[0, 2], K[1, 2]], Rotation.from_matrix(R).as_rotvec(), t]
    )

    def residual(params: FloatArray) -> FloatArray:
        r: FloatArray = (project_with_matrix(_compose(params), X) - x).reshape(-1)
        return r

    method = "lm" if 2 * len(X) >= start.size else "trf"
    solution = least_squares(residual, start, method=method, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if not np.all(np.isfinite(solution.x)):
        raise CalibrationError(f"DLT refinement diverged: {solution.message}")
    P = _compose(solution.x)
    P = P / np.linalg.norm(P[2, :3])
    residuals = project_with_matrix(P, X) - x
    rms = _rms(residuals)
    if rms > rms_linear:  # the refinement must never make things worse
        return DltResult(P_lin, K, R, t, rms_linear, rms_linear, linear_residuals, False)
    K, R, t = decompose_projection_matrix(P)
    return DltResult(P, K, R, t, rms, rms_linear, residuals, True)
