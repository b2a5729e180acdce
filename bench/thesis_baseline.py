"""The reference thesis' detection pipeline, written plainly, for timing comparisons.

Per frame (:func:`baseline_detect`, *the* baseline of ``bench/run.py``): scikit-learn DBSCAN on
the thesis features (Y_cam, r); the closest cluster by its nearest range (the thesis takes the
nearest object; a cluster with no point in the image is passed over for the next nearest);
``cv2.projectPoints`` on that cluster's points only; three box proposals; each crop stretched
to 256×256 and classified on its own by a torchvision ResNet18 (random weights: timing only)
in torch eager mode; cumulative voting. Box proposals and voting are lcfusion's own (the
thesis' rules), so that the two pipelines differ only where lcfusion made a different
engineering choice.

:func:`every_cluster_localise` is a *heavier variant*, not the baseline: it summarises and
projects every cluster in a Python loop (what lcfusion's own ``localise`` returns, so the
benchmark checks every cluster against it); ``bench/run.py`` times it on a labelled row.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from sklearn.cluster import DBSCAN

from lcfusion.core.clustering import ClusteringConfig, cluster_features
from lcfusion.core.geometry import Projection, laser_to_camera, optical_from_thesis, scan_to_points
from lcfusion.core.proposals import ProposalConfig, propose_boxes
from lcfusion.core.types import (
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    IntArray,
    LaserPoints,
    LaserScan,
    Prediction,
    ProjectionConvention,
    UInt8Image,
)
from lcfusion.core.voting import Vote, vote

#: The stages timed per frame, in order.
STAGES: tuple[str, ...] = ("localise", "select", "proposals", "crop", "classify", "vote", "total")

_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


def _project_cv2(
    points_camera_m: FloatArray, camera: CameraModel, extrinsic: Extrinsic
) -> Projection:
    """``cv2.projectPoints`` on every point in front (thesis or optical convention)."""
    thesis = extrinsic.convention is ProjectionConvention.THESIS
    optical = optical_from_thesis(points_camera_m) if thesis else points_camera_m
    depth = optical[:, 2].copy()
    front = depth > 1e-6
    uv = np.full((len(optical), 2), np.nan)
    if np.any(front):
        projected, _ = cv2.projectPoints(
            optical[front].reshape(-1, 1, 3),
            np.zeros(3),
            np.zeros(3),
            camera.K,
            camera.distortion if camera.distortion.size else np.zeros(4),
        )
        uv[front] = projected.reshape(-1, 2)
    if thesis:
        uv += [camera.width_px - 2.0 * camera.cx, camera.height_px - 2.0 * camera.cy]
    with np.errstate(invalid="ignore"):
        inside = (
            front
            & (uv[:, 0] >= -0.5)
            & (uv[:, 0] < camera.width_px - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] < camera.height_px - 0.5)
        )
    return Projection(uv, depth, front, inside)


@dataclass(frozen=True)
class ThesisLabels:
    """A scan's points (laser and camera frame, metres) and their scikit-learn DBSCAN labels."""

    points: LaserPoints
    points_camera_m: FloatArray
    labels: IntArray


def thesis_labels(scan: LaserScan, extrinsic: Extrinsic, config: ClusteringConfig) -> ThesisLabels:
    """scikit-learn DBSCAN on the thesis features (Y_cam, r); −1 marks noise."""
    points = scan_to_points(scan)
    points_camera = laser_to_camera(points.xyz_m, extrinsic)
    features = cluster_features(points, points_camera, "thesis", extrinsic.convention)
    if len(features) == 0:
        return ThesisLabels(points, points_camera, np.zeros(0, dtype=np.int64))
    labels = DBSCAN(eps=config.eps_m, min_samples=config.min_samples).fit_predict(features)
    return ThesisLabels(points, points_camera, labels)


def _summary(found: ThesisLabels, member: IntArray, label: int, projection: Projection) -> Cluster:
    """The :class:`Cluster` of the points ``member`` (``projection``: of those points only)."""
    points = found.points
    bearings = points.bearings_rad[member]
    xyz = points.xyz_m[member]
    first, last = int(np.argmin(bearings)), int(np.argmax(bearings))
    span, row, depth = None, None, None
    if np.any(projection.in_front):
        depth = float(np.median(projection.depth_m[projection.in_front]))
    if np.any(projection.in_image):
        uv = projection.uv_px[projection.in_image]
        span = (float(uv[:, 0].min()), float(uv[:, 0].max()))
        row = float(np.median(uv[:, 1]))
    return Cluster(
        label=label,
        points_laser_m=xyz,
        points_camera_m=found.points_camera_m[member],
        beam_index=points.beam_index[member],
        centroid_laser_m=xyz.mean(axis=0),
        nearest_m=float(points.ranges_m[member].min()),
        bearing_min_rad=float(bearings[first]),
        bearing_max_rad=float(bearings[last]),
        width_m=float(np.linalg.norm(xyz[last, :2] - xyz[first, :2])),
        pixel_span_u=span,
        pixel_v=row,
        depth_m=depth,
    )


def nearest_first(found: ThesisLabels) -> list[IntArray]:
    """Each cluster's member indices, nearest range first (then smallest bearing)."""
    points = found.points
    members = [
        np.flatnonzero(found.labels == k) for k in np.unique(found.labels[found.labels >= 0])
    ]
    members.sort(
        key=lambda m: (float(points.ranges_m[m].min()), float(points.bearings_rad[m].min()))
    )
    return members


def closest_cluster(
    found: ThesisLabels, camera: CameraModel, extrinsic: Extrinsic
) -> Cluster | None:
    """The thesis' choice: the nearest cluster, the only one projected and summarised.

    Clusters are taken by their nearest range (ties: smallest bearing); the first with a
    point in the image is the closest object (normally the first: further ones are projected
    only when a nearer cluster lies outside the camera's view). Its ``label`` is its rank by
    nearness among all clusters, as lcfusion numbers them.
    """
    for rank, member in enumerate(nearest_first(found)):
        projection = _project_cv2(found.points_camera_m[member], camera, extrinsic)
        if np.any(projection.in_image):
            return _summary(found, member, rank, projection)
    return None


def baseline_localise(
    scan: LaserScan, extrinsic: Extrinsic, camera: CameraModel, config: ClusteringConfig
) -> tuple[ThesisLabels, Cluster | None]:
    """The baseline's localisation: every point's DBSCAN label and the closest cluster."""
    found = thesis_labels(scan, extrinsic, config)
    return found, closest_cluster(found, camera, extrinsic)


def every_cluster_localise(
    scan: LaserScan, extrinsic: Extrinsic, camera: CameraModel, config: ClusteringConfig
) -> list[Cluster]:
    """Heavier variant (not the baseline): every cluster projected and summarised, nearest
    first, as lcfusion's ``localise`` returns them."""
    found = thesis_labels(scan, extrinsic, config)
    projection = _project_cv2(found.points_camera_m, camera, extrinsic)
    clusters = []
    for rank, member in enumerate(nearest_first(found)):
        part = Projection(
            projection.uv_px[member],
            projection.depth_m[member],
            projection.in_front[member],
            projection.in_image[member],
        )
        clusters.append(_summary(found, member, rank, part))
    return clusters


class ThesisResNet18:
    """torchvision ResNet18 (random weights) in torch eager mode, one crop per forward pass."""

    def __init__(self, labels: Sequence[str], threads: int | None = None) -> None:
        import torch
        import torchvision

        if threads is not None:
            torch.set_num_threads(threads)
        torch.manual_seed(0)
        self._torch = torch
        self._model = torchvision.models.resnet18(weights=None).eval()
        self._labels = tuple(labels)

    def classify_one(self, crop: UInt8Image, top_k: int = 5) -> Prediction:
        """Stretch to 256×256, normalise, forward, softmax, top-k."""
        torch = self._torch
        resized = cv2.resize(crop, (256, 256), interpolation=cv2.INTER_LINEAR)
        tensor = torch.from_numpy((resized.astype(np.float32) / 255.0 - _MEAN) / _STD)
        with torch.no_grad():
            logits = self._model(tensor.permute(2, 0, 1).unsqueeze(0))
            probabilities = torch.softmax(logits, dim=1)[0]
        values, indices = torch.topk(probabilities, top_k)
        return Prediction(
            tuple(
                (self._labels[i], float(p))
                for i, p in zip(indices.tolist(), values.tolist(), strict=True)
            )
        )


@dataclass
class BaselineResult:
    """The closest cluster, its vote and the per-stage milliseconds of one frame."""

    closest: Cluster | None
    vote: Vote | None
    timing_ms: dict[str, float] = field(default_factory=dict)


def baseline_detect(
    scan: LaserScan,
    image: UInt8Image,
    camera: CameraModel,
    extrinsic: Extrinsic,
    classifier: ThesisResNet18,
    clustering: ClusteringConfig,
    proposals: ProposalConfig,
) -> BaselineResult:
    """One frame of the thesis pipeline (closest object), timed per stage.

    ``localise`` is the DBSCAN of every point, ``select`` the closest cluster's projection
    and summary (:func:`closest_cluster`).
    """
    laps: dict[str, float] = {}
    start = last = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal last
        now = time.perf_counter()
        laps[stage] = (now - last) * 1e3
        last = now

    found = thesis_labels(scan, extrinsic, clustering)
    lap("localise")
    chosen = closest_cluster(found, camera, extrinsic)
    lap("select")
    boxes = propose_boxes(chosen, camera, extrinsic, proposals) if chosen else []
    lap("proposals")
    crops = [image[b.y0 : b.y1, b.x0 : b.x1] for b in boxes]
    lap("crop")
    predictions = [classifier.classify_one(crop) for crop in crops]
    lap("classify")
    result = vote(predictions) if predictions else None
    lap("vote")
    laps["total"] = (time.perf_counter() - start) * 1e3
    return BaselineResult(chosen, result, laps)
