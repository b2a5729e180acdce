"""Localisation: group a scan's points into objects with DBSCAN and summarise each cluster.

Feature sets (``ClusteringConfig.features``):

* ``"thesis"`` — the reference thesis' pair (Y_cam, r): the point's lateral coordinate in the
  camera frame (metres, left positive: thesis-frame Y, or −X of the optical frame) and its
  measured range r (metres). Objects at the same bearing but different depths separate by r;
  objects side by side separate by Y_cam.
* ``"xy"`` — plain laser-frame (x, y) in metres: Euclidean neighbourhoods in the scan plane.

Backends (``ClusteringConfig.backend``):

* ``"fast"`` (default) — :func:`lcfusion.core.fast_dbscan.fast_dbscan_labels`, an exact
  numpy DBSCAN: the same labels as scikit-learn's on the same features (tested on random
  and on every real scan of the shared data), about 20× faster on a 361-beam scan; it
  works along the beam order where it can prove that suffices
  (:mod:`lcfusion.core.scan_order_dbscan`).
* ``"sklearn"`` — scikit-learn's DBSCAN, the reference and the oracle of the tests.
* ``"breakpoint"`` — *not DBSCAN*: scan-order breakpoint segmentation
  (:func:`lcfusion.core.fast_dbscan.breakpoint_labels`): a new segment wherever consecutive
  points are more than ``eps_m`` apart in feature space; segments shorter than
  ``min_samples`` points are noise.

Noise points (label −1) are removed. Clusters come back ordered by nearest range and
relabelled 0, 1, … in that order.

One concern, DBSCAN clustering of scans and the cluster summaries, so the module is longer
than most.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from functools import lru_cache
from typing import Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.fast_dbscan import breakpoint_labels, fast_dbscan_labels
from lcfusion.core.geometry import (
    beam_table,
    project_points,
    project_undistorted,
    scan_arrays,
)
from lcfusion.core.types import (
    BoolArray,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    IntArray,
    LaserPoints,
    LaserScan,
    ProjectionConvention,
)
from lcfusion.errors import ClusteringError

__all__ = [
    "DEFAULT_CLUSTERING",
    "STAT_COLUMNS",
    "ClusterTable",
    "ClusteringConfig",
    "ScanFeatures",
    "SelectionMode",
    "bearing_order",
    "cluster_features",
    "cluster_labels",
    "clusters_from_table",
    "dbscan_labels",
    "localise",
    "scan_bearing_order",
    "scan_features",
    "select_clusters",
    "summarise_clusters",
]


class ClusteringConfig(BaseModel):
    """DBSCAN settings.

    Attributes:
        eps_m: neighbourhood radius in feature space, metres (both feature sets are metric).
        min_samples: points (the point itself included) within ``eps_m`` for a core point.
        features: ``"thesis"`` (Y_cam, r) or ``"xy"`` (laser-frame x, y).
        algorithm: scikit-learn's nearest-neighbour algorithm (``"sklearn"`` backend only).
        backend: ``"fast"`` (exact numpy DBSCAN), ``"sklearn"`` (the reference) or
            ``"breakpoint"`` (scan-order segmentation, not DBSCAN); see the module docstring.
        engine: what runs localisation in the app layer (``lcfusion.app.localisation``):
            ``"numba"`` the compiled localiser (same clusters, about 3× faster; needs the
            ``[numba]`` extra), ``"numpy"`` :func:`localise` here, ``"auto"`` the compiled
            one when numba is installed. :func:`localise` itself is always numpy.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    eps_m: float = Field(default=0.1, gt=0.0)
    min_samples: int = Field(default=3, ge=1)
    features: Literal["thesis", "xy"] = "thesis"
    algorithm: Literal["auto", "ball_tree", "kd_tree", "brute"] = "auto"
    backend: Literal["fast", "sklearn", "breakpoint"] = "fast"
    engine: Literal["auto", "numpy", "numba"] = "auto"


class SelectionMode(str, Enum):
    """Which clusters go on to recognition: the closest one (the thesis') or all of them."""

    CLOSEST = "closest"
    ALL = "all"


def cluster_features(
    points: LaserPoints, points_camera_m: FloatArray, features: str, convention: str
) -> FloatArray:
    """(N, 2) DBSCAN features for the points, metres (see the module docstring)."""
    return _features(points.xyz_m, points.ranges_m, points_camera_m, features, convention)


def _features(
    xyz_m: FloatArray,
    ranges_m: FloatArray,
    points_camera_m: FloatArray,
    features: str,
    convention: str,
) -> FloatArray:
    if features == "xy":
        return np.ascontiguousarray(xyz_m[:, :2])
    if features == "thesis":
        result = np.empty((ranges_m.size, 2))
        if ProjectionConvention(convention) is ProjectionConvention.THESIS:
            result[:, 0] = points_camera_m[:, 1]
        else:
            np.negative(points_camera_m[:, 0], out=result[:, 0])
        result[:, 1] = ranges_m
        return result
    raise ClusteringError(f"unknown feature set '{features}', expected 'thesis' or 'xy'")


def dbscan_labels(
    features: FloatArray,
    eps: float,
    min_samples: int,
    algorithm: str = "auto",
) -> IntArray:
    """scikit-learn DBSCAN labels for (N, D) features; −1 marks noise.

    Raises:
        ClusteringError: for ``eps <= 0``, ``min_samples < 1`` or non-finite features.
    """
    if not eps > 0.0:
        raise ClusteringError(f"eps must be positive, got {eps}")
    if min_samples < 1:
        raise ClusteringError(f"min_samples must be at least 1, got {min_samples}")
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2:
        raise ClusteringError(f"features must be (N, D), got shape {x.shape}")
    if x.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    if not np.all(np.isfinite(x)):
        raise ClusteringError("features contain NaN or inf; drop invalid beams first")
    # Imported here: scikit-learn costs ~1 s to import and the default backend does not need it.
    from sklearn.cluster import DBSCAN

    model = DBSCAN(eps=eps, min_samples=min_samples, algorithm=algorithm)
    labels: IntArray = model.fit_predict(x).astype(np.int64)
    return labels


def cluster_labels(features: FloatArray, config: ClusteringConfig) -> IntArray:
    """Labels of (N, D) features under ``config``'s backend; −1 marks noise.

    Raises:
        ClusteringError: for non-finite features or a shape other than (N, D).
    """
    if config.backend == "fast":
        return fast_dbscan_labels(features, config.eps_m, config.min_samples)
    if config.backend == "breakpoint":
        return breakpoint_labels(features, config.eps_m, config.min_samples)
    return dbscan_labels(features, config.eps_m, config.min_samples, config.algorithm)


def _segment_medians(
    values: FloatArray, mask: BoolArray, segment: IntArray, n_segments: int
) -> tuple[FloatArray, BoolArray]:
    """Per segment, the median of the ``values`` where ``mask``, and whether there is one.

    ``segment`` names each value's segment (0 … n_segments − 1). One lexsort orders the
    values within their segments; the median is the middle value, or the mean (a + b) / 2 of
    the two middle ones, exactly as ``np.median`` computes it. Entries of absent segments are
    meaningless.
    """
    chosen = mask.nonzero()[0]
    in_segment = segment[chosen]
    counts = np.bincount(in_segment, minlength=n_segments)
    present: BoolArray = counts > 0
    if chosen.size == 0:
        return np.zeros(n_segments), present
    kept = values[chosen]
    ordered = kept[np.lexsort((kept, in_segment))]
    first = counts.cumsum() - counts
    last = ordered.size - 1
    # Absent segments index first − 1 ≥ −1 or beyond the end: clipped, then ignored.
    low = ordered[np.minimum(first + (counts - 1) // 2, last)]
    high = ordered[np.minimum(first + counts // 2, last)]
    medians: FloatArray = (low + high) / 2
    return medians, present


def bearing_order(bearings_rad: FloatArray) -> int:
    """+1 when the bearings increase strictly, −1 when they decrease strictly, else 0."""
    if bearings_rad.size < 2:
        return 1
    if (bearings_rad[1:] > bearings_rad[:-1]).all():
        return 1
    if (bearings_rad[1:] < bearings_rad[:-1]).all():
        return -1
    return 0


def scan_bearing_order(scan: LaserScan) -> int:
    """+1 when a scan's bearings increase, −1 when they decrease (beam order), else 0.

    It holds for every subset of the scan's beams, so for every cluster's points too.
    """
    return _geometry_bearing_order(scan.angle_min_rad, scan.angle_increment_rad, scan.n_beams)


@lru_cache(maxsize=32)
def _geometry_bearing_order(angle_min_rad: float, angle_increment_rad: float, n_beams: int) -> int:
    return bearing_order(beam_table(angle_min_rad, angle_increment_rad, n_beams)[0])


def _extreme_positions(
    grouped_bearings: FloatArray, starts: IntArray, ends: IntArray
) -> tuple[IntArray, IntArray]:
    """Positions (grouped order) of each cluster's first argmin and first argmax bearing."""
    bounds = zip(starts.tolist(), ends.tolist(), strict=True)
    lowest, highest = [], []
    for s, e in bounds:
        lowest.append(s + int(np.argmin(grouped_bearings[s:e])))
        highest.append(s + int(np.argmax(grouped_bearings[s:e])))
    return np.asarray(lowest, dtype=np.int64), np.asarray(highest, dtype=np.int64)


def _pixel_summaries(
    camera_xyz: FloatArray,
    starts: IntArray,
    segment: IntArray,
    camera: CameraModel | None,
    convention: ProjectionConvention,
) -> list[FloatArray | BoolArray]:
    """Per cluster, the pixel columns of :data:`STAT_COLUMNS`: u_min, u_max, median row
    (pixels) over its points in the image, median depth (metres) over its points in front,
    in_view, has_depth (meaningless values where the flag is False, all False without a
    camera).

    ``camera_xyz`` holds the clusters' camera-frame points grouped by cluster, cluster ``c``
    starting at ``starts[c]``; ``segment`` names each point's cluster.
    """
    n_clusters = starts.size
    if camera is None:
        nothing, none = np.zeros(n_clusters), np.zeros(n_clusters, dtype=bool)
        return [nothing, nothing, nothing, nothing, none, none]
    fast = project_undistorted(camera_xyz, camera, convention)
    if fast is None:
        projection = project_points(camera_xyz, camera, convention)
        uv, depth, front, inside = (
            projection.uv_px,
            projection.depth_m,
            projection.in_front,
            projection.in_image,
        )
    else:
        uv, depth, front, inside = fast
    u = uv[:, 0]
    u_min = np.minimum.reduceat(np.where(inside, u, np.inf), starts)
    u_max = np.maximum.reduceat(np.where(inside, u, -np.inf), starts)
    # Depth (over points in front) and row (over points in the image) of every cluster in
    # one pass: two blocks of segments.
    medians, present = _segment_medians(
        np.concatenate((depth, uv[:, 1])),
        np.concatenate((front, inside)),
        np.concatenate((segment, segment + n_clusters)),
        2 * n_clusters,
    )
    return [
        u_min,
        u_max,
        medians[n_clusters:],
        medians[:n_clusters],
        present[n_clusters:],
        present[:n_clusters],
    ]


def summarise_clusters(
    points: LaserPoints,
    points_camera_m: FloatArray,
    labels: IntArray,
    camera: CameraModel | None = None,
    convention: ProjectionConvention = ProjectionConvention.OPTICAL,
) -> list[Cluster]:
    """Build a :class:`Cluster` for every non-noise label, ordered by nearest range.

    The pixel span and row come from the points that project inside ``camera``'s image
    (``None`` when there is no camera or no point is in view). Every statistic is computed
    for all clusters at once (one sort of the points by label); each cluster's arrays are
    read-only views, in point order, of one grouped copy.
    """
    return _summarise(
        points.xyz_m,
        points.beam_index,
        points.ranges_m,
        points.bearings_rad,
        np.asarray(points_camera_m, dtype=np.float64),
        np.asarray(labels),
        camera,
        ProjectionConvention(convention),
        bearing_order(points.bearings_rad),
    )


def _summarise(
    xyz_m: FloatArray,
    beam_index: IntArray,
    ranges_m: FloatArray,
    bearings_rad: FloatArray,
    points_camera_m: FloatArray,
    labels: IntArray,
    camera: CameraModel | None,
    convention: ProjectionConvention,
    bearing_order: int,
) -> list[Cluster]:
    """:func:`summarise_clusters` on plain arrays; ``bearing_order`` from :func:`bearing_order`."""
    member = (labels >= 0).nonzero()[0]
    if member.size == 0:
        return []
    member_labels = labels.take(member)
    by_label = member_labels.argsort(kind="stable")
    grouped = member.take(by_label)
    sizes = np.bincount(member_labels)
    segment = member_labels.take(by_label)
    if np.count_nonzero(sizes) < sizes.size:
        # Labels with gaps: number the clusters 0, 1, … in label order.
        present = sizes > 0
        segment = (present.cumsum() - 1).take(segment)
        sizes = sizes[present]
    ends = sizes.cumsum()
    starts = ends - sizes
    # ``take`` along axis 0: the same rows as ``array[grouped]`` at a fraction of the cost.
    xyz = xyz_m.take(grouped, axis=0)
    camera_xyz = points_camera_m.take(grouped, axis=0)
    beams = beam_index.take(grouped)
    for array in (xyz, camera_xyz, beams):
        array.setflags(write=False)
    bearings = bearings_rad.take(grouped)
    nearest = np.minimum.reduceat(ranges_m.take(grouped), starts)
    # reduceat sums in another order than ``mean(axis=0)``: equal to within rounding.
    centroids = np.add.reduceat(xyz, starts, axis=0)
    centroids /= sizes[:, None]
    centroids.setflags(write=False)
    # Members keep their point order, so with monotonic bearings the extremes are the ends.
    if bearing_order > 0:
        first, last = starts, ends - 1
    elif bearing_order < 0:
        first, last = ends - 1, starts
    else:
        first, last = _extreme_positions(bearings, starts, ends)
    chord = xyz.take(last, axis=0)[:, :2] - xyz.take(first, axis=0)[:, :2]
    widths = np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1])
    first_bearings = bearings.take(first)
    stats = np.column_stack(
        (
            nearest,
            first_bearings,
            bearings.take(last),
            widths,
            *_pixel_summaries(camera_xyz, starts, segment, camera, convention),
        )
    )
    bounds = np.column_stack((starts, ends))
    # Nearest first; ties by the first bearing, then by label (a stable sort).
    order = np.lexsort((first_bearings, nearest))
    return clusters_from_table(
        ClusterTable(xyz, camera_xyz, beams, bounds, centroids, stats, order)
    )


#: Columns of :attr:`ClusterTable.stats`, per cluster: the :class:`Cluster` fields of these
#: names (u_min_px, u_max_px: ``pixel_span_u``; v_median_px: ``pixel_v``; depth_median_m:
#: ``depth_m``), then two flags, 1.0 or 0.0: any point in the image, any point in front.
STAT_COLUMNS = (
    "nearest_m",
    "bearing_min_rad",
    "bearing_max_rad",
    "width_m",
    "u_min_px",
    "u_max_px",
    "v_median_px",
    "depth_median_m",
    "in_view",
    "has_depth",
)


class ClusterTable(NamedTuple):
    """Every cluster of one scan as arrays, clusters in label order (what a localiser
    computes before :func:`clusters_from_table` builds the clusters: the numpy one here,
    the compiled one of ``lcfusion.adapters``).

    Attributes:
        points_laser_m: (M, 3) the clusters' points grouped by cluster (cluster ``c`` in rows
            ``bounds[c, 0]:bounds[c, 1]``, its points in point order), laser frame, metres;
            read-only.
        points_camera_m: (M, 3) the same points in the camera frame, metres; read-only.
        beam_index: (M,) their beam indices; read-only.
        bounds: (K, 2) each cluster's first and past-the-end row.
        centroids_laser_m: (K, 3) mean point per cluster, laser frame, metres; read-only.
        stats: (K, 10) per cluster the :data:`STAT_COLUMNS`; a span or row where
            ``in_view`` is 0, a depth where ``has_depth`` is 0, is meaningless.
        order: (K,) the output order: nearest first, ties by the first bearing, then label.
    """

    points_laser_m: FloatArray
    points_camera_m: FloatArray
    beam_index: IntArray
    bounds: IntArray
    centroids_laser_m: FloatArray
    stats: FloatArray
    order: IntArray


def clusters_from_table(table: ClusterTable) -> list[Cluster]:
    """The table's clusters in ``table.order``, relabelled 0, 1, … in that order; each
    cluster's arrays are views of the table's."""
    xyz, camera_xyz, beams = table.points_laser_m, table.points_camera_m, table.beam_index
    centroid_rows = list(table.centroids_laser_m)
    rows, bounds = table.stats.tolist(), table.bounds.tolist()
    new, setattr_ = object.__new__, object.__setattr__
    clusters: list[Cluster] = []
    # Setting ``__dict__`` at once skips the frozen dataclass' per-field ``__setattr__``
    # (``Cluster`` has no ``__post_init__``: the fields are valid by construction).
    for label, index in enumerate(table.order.tolist()):
        s, e = bounds[index]
        nearest, b_min, b_max, width, u_min, u_max, row, depth, in_view, has_depth = rows[index]
        cluster = new(Cluster)
        setattr_(
            cluster,
            "__dict__",
            {
                "label": label,
                "points_laser_m": xyz[s:e],
                "points_camera_m": camera_xyz[s:e],
                "beam_index": beams[s:e],
                "centroid_laser_m": centroid_rows[index],
                "nearest_m": nearest,
                "bearing_min_rad": b_min,
                "bearing_max_rad": b_max,
                "width_m": width,
                "pixel_span_u": (u_min, u_max) if in_view else None,
                "pixel_v": row if in_view else None,
                "depth_m": depth if has_depth else None,
            },
        )
        clusters.append(cluster)
    return clusters


class ScanFeatures(NamedTuple):
    """A scan's valid returns ready for clustering (what every localiser starts from).

    Attributes:
        xyz_m: (N, 3) points, laser frame, metres.
        beam_index: (N,) their beams.
        ranges_m: (N,) measured ranges, metres.
        bearings_rad: (N,) beam bearings, radians (laser frame).
        points_camera_m: (N, 3) the points in the extrinsic's camera frame, metres.
        features: (N, 2) DBSCAN features (see the module docstring), C-contiguous.
        convention: the extrinsic's projection convention.
        bearing_order: +1 / −1 when the bearings increase / decrease along the points, else 0.
    """

    xyz_m: FloatArray
    beam_index: IntArray
    ranges_m: FloatArray
    bearings_rad: FloatArray
    points_camera_m: FloatArray
    features: FloatArray
    convention: ProjectionConvention
    bearing_order: int


#: Defaults of :func:`localise`, built once (pydantic and Transform3D validate on creation).
DEFAULT_CLUSTERING = ClusteringConfig()
_LASER_AS_CAMERA = Extrinsic.thesis((0.0, 0.0, 0.0))


def scan_features(
    scan: LaserScan,
    extrinsic: Extrinsic | None = None,
    config: ClusteringConfig | None = None,
    z_m: float = 0.0,
) -> ScanFeatures:
    """Points, camera-frame points and DBSCAN features of a scan's valid returns.

    Without an extrinsic the camera frame is taken to be the laser frame under the thesis
    convention (lateral coordinate = laser Y).

    Raises:
        ClusteringError: for an unknown feature set.
    """
    config = config if config is not None else DEFAULT_CLUSTERING
    extrinsic = extrinsic if extrinsic is not None else _LASER_AS_CAMERA
    xyz, beams, ranges, bearings = scan_arrays(scan, z_m)
    points_camera = extrinsic.laser_to_camera.apply(xyz)
    convention = ProjectionConvention(extrinsic.convention)
    features = _features(xyz, ranges, points_camera, config.features, convention)
    order = scan_bearing_order(scan)
    return ScanFeatures(xyz, beams, ranges, bearings, points_camera, features, convention, order)


def localise(
    scan: LaserScan,
    extrinsic: Extrinsic | None = None,
    camera: CameraModel | None = None,
    config: ClusteringConfig | None = None,
    z_m: float = 0.0,
) -> list[Cluster]:
    """Scan → points → camera frame → DBSCAN → clusters (nearest first), in numpy.

    Without an extrinsic the camera frame is taken to be the laser frame under the thesis
    convention (lateral coordinate = laser Y), which is what a localisation-only run needs.
    Without a camera the clusters carry no pixel span. ``config.engine`` is not read here:
    this *is* the numpy engine (``lcfusion.app.localisation`` chooses between engines).
    """
    config = config if config is not None else DEFAULT_CLUSTERING
    inputs = scan_features(scan, extrinsic, config, z_m)
    labels = cluster_labels(inputs.features, config)
    return _summarise(
        inputs.xyz_m,
        inputs.beam_index,
        inputs.ranges_m,
        inputs.bearings_rad,
        inputs.points_camera_m,
        labels,
        camera,
        inputs.convention,
        inputs.bearing_order,
    )


def select_clusters(
    clusters: Sequence[Cluster],
    mode: SelectionMode | str = SelectionMode.CLOSEST,
    require_in_view: bool = True,
) -> list[Cluster]:
    """Pick the clusters to recognise: the closest one, or all of them (nearest first).

    With ``require_in_view`` only clusters with a pixel span (at least one point inside the
    image) are eligible, so "closest" means the closest object the camera can see.
    """
    if SelectionMode(mode) is SelectionMode.CLOSEST:
        # The first of the nearest, which the stable sort below would put first.
        best: Cluster | None = None
        for cluster in clusters:
            if cluster.pixel_span_u is None and require_in_view:
                continue
            if best is None or _nearness(cluster) < _nearness(best):
                best = cluster
        return [] if best is None else [best]
    eligible = [c for c in clusters if c.pixel_span_u is not None or not require_in_view]
    eligible.sort(key=_nearness)
    return eligible


def _nearness(cluster: Cluster) -> tuple[float, float]:
    """Sort key of :func:`select_clusters`: nearest range, then first bearing."""
    return cluster.nearest_m, cluster.bearing_min_rad
