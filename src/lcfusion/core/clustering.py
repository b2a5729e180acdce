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
  and on every real scan of the shared data), about 10× faster on a scan.
* ``"sklearn"`` — scikit-learn's DBSCAN, the reference and the oracle of the tests.
* ``"breakpoint"`` — *not DBSCAN*: scan-order breakpoint segmentation
  (:func:`lcfusion.core.fast_dbscan.breakpoint_labels`): a new segment wherever consecutive
  points are more than ``eps_m`` apart in feature space; segments shorter than
  ``min_samples`` points are noise.

Noise points (label −1) are removed. Clusters come back ordered by nearest range and
relabelled 0, 1, … in that order.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.fast_dbscan import breakpoint_labels, fast_dbscan_labels
from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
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
    "ClusteringConfig",
    "SelectionMode",
    "cluster_features",
    "cluster_labels",
    "dbscan_labels",
    "localise",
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
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    eps_m: float = Field(default=0.1, gt=0.0)
    min_samples: int = Field(default=3, ge=1)
    features: Literal["thesis", "xy"] = "thesis"
    algorithm: Literal["auto", "ball_tree", "kd_tree", "brute"] = "auto"
    backend: Literal["fast", "sklearn", "breakpoint"] = "fast"


class SelectionMode(str, Enum):
    """Which clusters go on to recognition: the closest one (the thesis') or all of them."""

    CLOSEST = "closest"
    ALL = "all"


def cluster_features(
    points: LaserPoints, points_camera_m: FloatArray, features: str, convention: str
) -> FloatArray:
    """(N, 2) DBSCAN features for the points, metres (see the module docstring)."""
    if features == "xy":
        return np.ascontiguousarray(points.xyz_m[:, :2])
    if features == "thesis":
        if ProjectionConvention(convention) is ProjectionConvention.THESIS:
            lateral = points_camera_m[:, 1]
        else:
            lateral = -points_camera_m[:, 0]
        return np.stack([lateral, points.ranges_m], axis=1)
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


def _segment_statistics(
    values: FloatArray, mask: BoolArray, segment: IntArray, n_segments: int
) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """Per segment, over the ``values`` where ``mask``: median, minimum, maximum, presence.

    ``segment`` names each value's segment (0 … n_segments − 1). One lexsort orders the
    values within their segments; the median is the middle value, or the mean (a + b) / 2 of
    the two middle ones, exactly as ``np.median`` computes it. Entries of absent segments are
    meaningless.
    """
    chosen = np.flatnonzero(mask)
    counts = np.bincount(segment[chosen], minlength=n_segments)
    present: BoolArray = counts > 0
    if chosen.size == 0:
        nothing = np.zeros(n_segments)
        return nothing, nothing, nothing, present
    kept = values[chosen]
    ordered = kept[np.lexsort((kept, segment[chosen]))]
    first = np.cumsum(counts) - counts
    last = ordered.size - 1
    # Absent segments index first − 1 ≥ −1 or beyond the end: clipped, then ignored.
    low = ordered[np.minimum(first + (counts - 1) // 2, last)]
    high = ordered[np.minimum(first + counts // 2, last)]
    medians: FloatArray = (low + high) / 2
    minima: FloatArray = ordered[np.minimum(first, last)]
    maxima: FloatArray = ordered[np.minimum(first + counts - 1, last)]
    return medians, minima, maxima, present


def _extreme_bearings(
    bearings_rad: FloatArray, grouped_bearings: FloatArray, starts: IntArray, ends: IntArray
) -> tuple[IntArray, IntArray]:
    """Positions (in grouped order) of each cluster's first argmin and first argmax bearing."""
    step = np.diff(bearings_rad)
    # Members keep their point order, so with monotonic bearings the extremes are the ends.
    if np.all(step > 0.0):
        return starts, ends - 1
    if np.all(step < 0.0):
        return ends - 1, starts
    lowest = [s + int(np.argmin(grouped_bearings[s:e])) for s, e in zip(starts, ends, strict=True)]
    highest = [s + int(np.argmax(grouped_bearings[s:e])) for s, e in zip(starts, ends, strict=True)]
    return np.asarray(lowest, dtype=np.int64), np.asarray(highest, dtype=np.int64)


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
    labels = np.asarray(labels)
    member = np.flatnonzero(labels >= 0)
    if member.size == 0:
        return []
    grouped = member[np.argsort(labels[member], kind="stable")]
    grouped_labels = labels[grouped]
    new = np.empty(grouped.size, dtype=np.bool_)
    new[0] = True
    np.not_equal(grouped_labels[1:], grouped_labels[:-1], out=new[1:])
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], grouped.size)
    sizes = ends - starts
    n_clusters = starts.size
    xyz = points.xyz_m[grouped]
    camera_xyz = np.asarray(points_camera_m, dtype=np.float64)[grouped]
    beams = points.beam_index[grouped]
    for array in (xyz, camera_xyz, beams):
        array.setflags(write=False)
    bearings = points.bearings_rad[grouped]
    nearest = np.minimum.reduceat(points.ranges_m[grouped], starts)
    # reduceat sums in another order than ``mean(axis=0)``: equal to within rounding.
    centroids = np.add.reduceat(xyz, starts, axis=0) / sizes[:, None]
    centroids.setflags(write=False)
    first, last = _extreme_bearings(points.bearings_rad, bearings, starts, ends)
    chord = xyz[last, :2] - xyz[first, :2]
    widths = np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1])
    bearing_first, bearing_last = bearings[first], bearings[last]
    spans: list[tuple[float, float] | None] = [None] * n_clusters
    rows: list[float | None] = [None] * n_clusters
    depths: list[float | None] = [None] * n_clusters
    if camera is not None:
        projection = project_points(np.asarray(points_camera_m), camera, convention)
        segment = np.cumsum(new) - 1
        # Depth (over points in front), row and column (over points in the image) of every
        # cluster in one pass: three blocks of segments.
        front = projection.in_front[grouped]
        visible = projection.in_image[grouped]
        uv = projection.uv_px[grouped]
        medians, minima, maxima, present = _segment_statistics(
            np.concatenate([projection.depth_m[grouped], uv[:, 1], uv[:, 0]]),
            np.concatenate([front, visible, visible]),
            np.concatenate([segment, segment + n_clusters, segment + 2 * n_clusters]),
            3 * n_clusters,
        )
        median_list, present_list = medians.tolist(), present.tolist()
        u_min, u_max = minima[2 * n_clusters :].tolist(), maxima[2 * n_clusters :].tolist()
        for index in range(n_clusters):
            if present_list[index]:
                depths[index] = median_list[index]
            if present_list[n_clusters + index]:
                rows[index] = median_list[n_clusters + index]
                spans[index] = (u_min[index], u_max[index])
    nearest_list, first_list = nearest.tolist(), bearing_first.tolist()
    last_list, width_list = bearing_last.tolist(), widths.tolist()
    start_list, end_list = starts.tolist(), ends.tolist()
    clusters: list[Cluster] = []
    # Nearest first; ties by the first bearing, then by label (a stable sort, as before).
    for label, index in enumerate(np.lexsort((bearing_first, nearest)).tolist()):
        s, e = start_list[index], end_list[index]
        clusters.append(
            Cluster(
                label=label,
                points_laser_m=xyz[s:e],
                points_camera_m=camera_xyz[s:e],
                beam_index=beams[s:e],
                centroid_laser_m=centroids[index],
                nearest_m=nearest_list[index],
                bearing_min_rad=first_list[index],
                bearing_max_rad=last_list[index],
                width_m=width_list[index],
                pixel_span_u=spans[index],
                pixel_v=rows[index],
                depth_m=depths[index],
            )
        )
    return clusters


def localise(
    scan: LaserScan,
    extrinsic: Extrinsic | None = None,
    camera: CameraModel | None = None,
    config: ClusteringConfig | None = None,
    z_m: float = 0.0,
) -> list[Cluster]:
    """Scan → points → camera frame → DBSCAN → clusters (nearest first).

    Without an extrinsic the camera frame is taken to be the laser frame under the thesis
    convention (lateral coordinate = laser Y), which is what a localisation-only run needs.
    Without a camera the clusters carry no pixel span.
    """
    config = config or ClusteringConfig()
    extrinsic = extrinsic or Extrinsic.thesis((0.0, 0.0, 0.0))
    points = scan_to_points(scan, z_m=z_m)
    points_camera = laser_to_camera(points.xyz_m, extrinsic)
    features = cluster_features(points, points_camera, config.features, extrinsic.convention)
    labels = cluster_labels(features, config)
    return summarise_clusters(points, points_camera, labels, camera, extrinsic.convention)


def select_clusters(
    clusters: Sequence[Cluster],
    mode: SelectionMode | str = SelectionMode.CLOSEST,
    require_in_view: bool = True,
) -> list[Cluster]:
    """Pick the clusters to recognise: the closest one, or all of them (nearest first).

    With ``require_in_view`` only clusters with a pixel span (at least one point inside the
    image) are eligible, so "closest" means the closest object the camera can see.
    """
    mode = SelectionMode(mode)
    eligible = [c for c in clusters if c.pixel_span_u is not None or not require_in_view]
    eligible.sort(key=lambda c: (c.nearest_m, c.bearing_min_rad))
    if mode is SelectionMode.CLOSEST:
        return eligible[:1]
    return eligible
