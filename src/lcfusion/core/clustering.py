"""Localisation: group a scan's points into objects with DBSCAN and summarise each cluster.

Feature sets (``ClusteringConfig.features``):

* ``"thesis"`` — the reference thesis' pair (Y_cam, r): the point's lateral coordinate in the
  camera frame (metres, left positive: thesis-frame Y, or −X of the optical frame) and its
  measured range r (metres). Objects at the same bearing but different depths separate by r;
  objects side by side separate by Y_cam.
* ``"xy"`` — plain laser-frame (x, y) in metres: Euclidean neighbourhoods in the scan plane.

DBSCAN is scikit-learn's (the reference backend); noise points (label −1) are removed.
Clusters come back ordered by nearest range and relabelled 0, 1, … in that order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from enum import Enum
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from sklearn.cluster import DBSCAN

from lcfusion.core.geometry import laser_to_camera, project_points, scan_to_points
from lcfusion.core.types import (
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
        algorithm: scikit-learn's nearest-neighbour algorithm, stated explicitly.
        backend: the DBSCAN implementation; ``"sklearn"`` is the reference.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    eps_m: float = Field(default=0.1, gt=0.0)
    min_samples: int = Field(default=3, ge=1)
    features: Literal["thesis", "xy"] = "thesis"
    algorithm: Literal["auto", "ball_tree", "kd_tree", "brute"] = "auto"
    backend: Literal["sklearn"] = "sklearn"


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
    model = DBSCAN(eps=eps, min_samples=min_samples, algorithm=algorithm)
    labels: IntArray = model.fit_predict(x).astype(np.int64)
    return labels


def summarise_clusters(
    points: LaserPoints,
    points_camera_m: FloatArray,
    labels: IntArray,
    camera: CameraModel | None = None,
    convention: ProjectionConvention = ProjectionConvention.OPTICAL,
) -> list[Cluster]:
    """Build a :class:`Cluster` for every non-noise label, ordered by nearest range.

    The pixel span and row come from the points that project inside ``camera``'s image
    (``None`` when there is no camera or no point is in view).
    """
    if camera is not None and len(points):
        projection = project_points(points_camera_m, camera, convention)
    else:
        projection = None
    clusters: list[tuple[float, float, Cluster]] = []
    for label in np.unique(labels[labels >= 0]):
        member = np.flatnonzero(labels == label)
        bearings = points.bearings_rad[member]
        xyz = points.xyz_m[member]
        first, last = int(np.argmin(bearings)), int(np.argmax(bearings))
        span: tuple[float, float] | None = None
        row: float | None = None
        depth: float | None = None
        if projection is not None:
            front = projection.in_front[member]
            if np.any(front):
                depth = float(np.median(projection.depth_m[member][front]))
            visible = projection.in_image[member]
            if np.any(visible):
                uv = projection.uv_px[member][visible]
                span = (float(uv[:, 0].min()), float(uv[:, 0].max()))
                row = float(np.median(uv[:, 1]))
        nearest = float(points.ranges_m[member].min())
        cluster = Cluster(
            label=-1,
            points_laser_m=xyz,
            points_camera_m=points_camera_m[member],
            beam_index=points.beam_index[member],
            centroid_laser_m=xyz.mean(axis=0),
            nearest_m=nearest,
            bearing_min_rad=float(bearings[first]),
            bearing_max_rad=float(bearings[last]),
            width_m=float(np.linalg.norm(xyz[last, :2] - xyz[first, :2])),
            pixel_span_u=span,
            pixel_v=row,
            depth_m=depth,
        )
        clusters.append((nearest, float(bearings[first]), cluster))
    clusters.sort(key=lambda item: (item[0], item[1]))
    return [replace(cluster, label=index) for index, (_, _, cluster) in enumerate(clusters)]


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
    labels = dbscan_labels(features, config.eps_m, config.min_samples, config.algorithm)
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
