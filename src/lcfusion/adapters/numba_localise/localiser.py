"""The compiled localiser: :func:`lcfusion.core.clustering.localise`'s clusters, from numba loops.

Scans of more than :data:`COMPILED_MAX_BEAMS` beams go to numpy's engine instead.

``compiled_localise`` has ``localise``'s signature and returns the same clusters: the same
members, labels, order and summaries, bit for bit. In the common case — ``backend="fast"``,
a translation-only extrinsic (the thesis'), no camera or an undistorted one — one compiled
call goes from the ranges to the summaries, with numpy's operations in numpy's order.
Otherwise the points, camera-frame points and features come from numpy
(:func:`~lcfusion.core.clustering.scan_features`), other backends (``sklearn``,
``breakpoint``) label them in numpy, a distorted camera projects them with
:func:`~lcfusion.core.geometry.project_points`, and the compiled kernels do the rest.

numba compiles the kernels on first use (about 6–12 s, once per machine: the compiled code is
cached on disk, and later processes load it in well under a second); :func:`warm_up` does it
ahead of the first scan (``lcfusion.app.localisation`` runs it on a background thread).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lcfusion.core.clustering import (
    DEFAULT_CLUSTERING,
    ClusteringConfig,
    ClusterTable,
    cluster_labels,
    clusters_from_table,
    localise,
    scan_bearing_order,
    scan_features,
)
from lcfusion.core.fast_dbscan import checked_features
from lcfusion.core.geometry import (
    beam_table,
    is_undistorted_pinhole,
    pinhole_intrinsics,
    project_points,
)
from lcfusion.core.types import (
    BoolArray,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    IntArray,
    LaserScan,
    ProjectionConvention,
    Transform3D,
)
from lcfusion.errors import ClusteringError

from .kernels import (
    FEATURE_MODES,
    PROJECTION_MODES,
    dbscan_labels,
    localise_translated,
    summarise,
)

__all__ = ["COMPILED_MAX_BEAMS", "compiled_labels", "compiled_localise", "warm_up"]

#: Scans of more beams than this are localised by numpy's engine (the same clusters): the
#: compiled DBSCAN keeps every candidate pair, which grows with the square of the points that
#: lie close together (60 000 beams on one wall: about 600 MB), numpy's stays linear.
COMPILED_MAX_BEAMS = 20_000

_NO_INTRINSICS = np.zeros(6)
_NO_UV = np.zeros((0, 2))
_NO_VALUES = np.zeros(0)
_NO_FLAGS = np.zeros(0, dtype=np.bool_)
_NO_PROJECTION: tuple[FloatArray, FloatArray, BoolArray, BoolArray] = (
    _NO_UV,
    _NO_VALUES,
    _NO_FLAGS,
    _NO_FLAGS,
)


def compiled_labels(features: FloatArray, eps: float, min_samples: int) -> IntArray:
    """scikit-learn's DBSCAN labels of (N, 2) features, compiled (−1 marks noise).

    Raises:
        ClusteringError: for eps ≤ 0 or non-finite, non-finite features, a shape other
            than (N, 2), min_samples < 1.
    """
    x = checked_features(features, eps)
    if x.shape[1] != 2:
        raise ClusteringError(f"the compiled DBSCAN takes (N, 2) features, got {x.shape}")
    if min_samples < 1:
        raise ClusteringError(f"min_samples must be at least 1, got {min_samples}")
    return dbscan_labels(x, float(eps), int(min_samples))


def _intrinsics(camera: CameraModel) -> FloatArray:
    """(fx, fy, cx, cy, W, H) as the kernels take them."""
    return np.array([*pinhole_intrinsics(camera), camera.width_px, camera.height_px])


def _projection_mode(camera: CameraModel | None, convention: ProjectionConvention) -> int:
    """The kernels' projection mode: no camera, undistorted (thesis / optical), or ``given``
    (a distorted camera: projected beforehand with OpenCV's model)."""
    if camera is None:
        return PROJECTION_MODES["none"]
    if not is_undistorted_pinhole(camera):
        return PROJECTION_MODES["given"]
    return PROJECTION_MODES["thesis" if convention == ProjectionConvention.THESIS else "optical"]


class _Plan(NamedTuple):
    """The single-call kernel's arguments that depend on the set-up only, not on the scan."""

    translation_m: FloatArray
    feature_mode: int
    eps: float
    min_samples: int
    projection_mode: int
    intrinsics: FloatArray


def _single_call_plan(
    extrinsic: Extrinsic | None, camera: CameraModel | None, config: ClusteringConfig
) -> _Plan | None:
    """The :func:`localise_translated` set-up, or ``None`` when that kernel does not apply.

    It applies to the exact DBSCAN (``backend="fast"``, finite eps), a translation-only
    extrinsic and no camera or an undistorted one.
    """
    convention = ProjectionConvention(
        extrinsic.convention if extrinsic is not None else ProjectionConvention.THESIS
    )
    mode = _projection_mode(camera, convention)
    transform = extrinsic.laser_to_camera if extrinsic is not None else None
    if (
        config.backend != "fast"
        or mode == PROJECTION_MODES["given"]
        or not np.isfinite(config.eps_m)
        or (transform is not None and not transform.translation_only)
    ):
        return None
    features = "xy" if config.features == "xy" else "thesis-" + convention.value
    return _Plan(
        translation_m=transform.translation_m if transform is not None else np.zeros(3),
        feature_mode=FEATURE_MODES[features],
        eps=float(config.eps_m),
        min_samples=int(config.min_samples),
        projection_mode=mode,
        intrinsics=_intrinsics(camera) if camera is not None else _NO_INTRINSICS,
    )


class _SetUp(NamedTuple):
    """What a call needs besides the ranges: its plan and the scan geometry's tables."""

    key: tuple[object, ...]
    plan: _Plan | None
    geometry: tuple[FloatArray, FloatArray, FloatArray, int]


#: The last call's set-up: a robot localises scan after scan with one set-up, and comparing
#: its key by identity costs less than building the plan (or hashing a configuration).
_last_set_up: list[_SetUp] = []


def compiled_localise(
    scan: LaserScan,
    extrinsic: Extrinsic | None = None,
    camera: CameraModel | None = None,
    config: ClusteringConfig | None = None,
    z_m: float = 0.0,
) -> list[Cluster]:
    """:func:`lcfusion.core.clustering.localise`, compiled: the same clusters, nearest first.

    Raises:
        ClusteringError: for invalid DBSCAN parameters or an unknown feature set.
    """
    config = config if config is not None else DEFAULT_CLUSTERING
    if scan.n_beams > COMPILED_MAX_BEAMS:
        return localise(scan, extrinsic, camera, config, z_m)
    key = (extrinsic, camera, config, scan.angle_min_rad, scan.angle_increment_rad, scan.n_beams)
    if _last_set_up and _last_set_up[0].key == key:  # compared by identity first
        set_up = _last_set_up[0]
    else:
        set_up = _SetUp(
            key,
            _single_call_plan(extrinsic, camera, config),
            (
                *beam_table(scan.angle_min_rad, scan.angle_increment_rad, scan.n_beams),
                scan_bearing_order(scan),
            ),
        )
        _last_set_up[:] = [set_up]
    plan = set_up.plan
    bearings, cosines, sines, order = set_up.geometry
    if plan is None:
        return _localise_general(scan, extrinsic, camera, config, z_m)
    arrays = localise_translated(
        scan.ranges_m,
        bearings,
        cosines,
        sines,
        scan.range_min_m,
        scan.range_max_m,
        float(z_m),
        plan.translation_m,
        plan.feature_mode,
        plan.eps,
        plan.min_samples,
        plan.projection_mode,
        plan.intrinsics,
        order,
    )
    return clusters_from_table(_table(arrays))


def _localise_general(
    scan: LaserScan,
    extrinsic: Extrinsic | None,
    camera: CameraModel | None,
    config: ClusteringConfig,
    z_m: float,
) -> list[Cluster]:
    """Points, features, and labels of other backends in numpy; summaries compiled."""
    inputs = scan_features(scan, extrinsic, config, z_m)
    if config.backend == "fast":
        labels = compiled_labels(inputs.features, config.eps_m, config.min_samples)
    else:
        labels = cluster_labels(inputs.features, config)
    mode = _projection_mode(camera, inputs.convention)
    given: tuple[FloatArray, FloatArray, BoolArray, BoolArray] = _NO_PROJECTION
    if mode == PROJECTION_MODES["given"] and camera is not None:
        projection = project_points(inputs.points_camera_m, camera, inputs.convention)
        given = (projection.uv_px, projection.depth_m, projection.in_front, projection.in_image)
    arrays = summarise(
        labels,
        inputs.xyz_m,
        inputs.points_camera_m,
        inputs.beam_index,
        inputs.ranges_m,
        inputs.bearings_rad,
        mode,
        _intrinsics(camera) if camera is not None else _NO_INTRINSICS,
        *given,
        inputs.bearing_order,
    )
    return clusters_from_table(_table(arrays))


def _table(
    arrays: tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray, IntArray],
) -> ClusterTable:
    """The kernels' result as core's :class:`ClusterTable`, its arrays read-only."""
    for array in arrays[:3] + arrays[4:5]:
        array.setflags(write=False)
    return ClusterTable(*arrays)


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel for the set-ups robots use.

    Localises a small scan four ways: the thesis' translation-only extrinsic with an
    undistorted camera, and no extrinsic nor camera (the single-call kernel), a rotated
    optical extrinsic with an undistorted camera, and the same with a distorted one (DBSCAN
    and summaries as separate kernels, the projection given). The results are discarded;
    later scans of those set-ups run compiled code at once. Several seconds with an empty
    cache, ≈ 0.3 s with a full one.
    """
    ranges = np.full(32, 2.0)
    ranges[10:14] = 1.0
    scan = LaserScan(0.0, "laser", -0.4, 0.025, 0.02, 8.0, ranges)
    camera = CameraModel.from_intrinsics(100.0, 100.0, 49.5, 39.5, 100, 80)
    distorted = CameraModel.from_intrinsics(100.0, 100.0, 49.5, 39.5, 100, 80, (0.1, 0.0, 0, 0))
    optical = Extrinsic(Transform3D.from_rpy(-math.pi / 2, 0.0, -math.pi / 2, (0.0, 0.1, 0.0)))
    compiled_localise(scan, Extrinsic.thesis(), camera)
    compiled_localise(scan)  # no extrinsic: a writable zero translation, another signature
    compiled_localise(scan, optical, camera)
    compiled_localise(scan, optical, distorted)
