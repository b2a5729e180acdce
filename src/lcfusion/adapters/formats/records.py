"""JSON records of clusters, detections and frames: the one place their schema lives.

``detect --json``, ``detections.json``, the bag runner's ``detections.jsonl``, the ROS node
and the simulator all write these records, so every output of lcfusion reads the same.

Schema (every number a JSON number, never NaN; laser frame, metres, radians, pixels)::

    frame     = {"stamp": float,                     # the scan's stamp, seconds
                 "clusters": [cluster, ...],         # every cluster, nearest first
                 "detections": [detection, ...],
                 "timing_ms": {stage: float, ...}}
    cluster   = {"label": int,                       # cluster id in this scan
                 "centroid": [x, y],                 # laser frame, metres
                 "nearest_m": float,                 # smallest measured range
                 "n_points": int,
                 "bearing_rad": float}               # bearing of the centroid
    detection = {"label": str,                       # ImageNet class name
                 "score": float,                     # voting score
                 "probability": float,               # chosen box's probability of label
                 "distance_m": float,                # cluster's nearest range
                 "bearing_rad": float,               # cluster centroid's bearing
                 "box_xyxy": [x0, y0, x1, y1],       # chosen box, pixels, x1/y1 exclusive
                 "proposals": [[x0, y0, x1, y1], ...],  # all boxes, lowest first
                 "cluster": int,                     # label of the cluster
                 "scheme": "cumulative" | "simple"}
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from lcfusion.core.types import Cluster, Detection
from lcfusion.errors import FormatError

__all__ = ["cluster_record", "detection_record", "detections_record", "frame_record"]


def _number(value: float) -> float:
    """A finite float for JSON (the records never carry NaN; this guards the invariant)."""
    number = float(value)
    if not math.isfinite(number):
        raise FormatError(f"cannot serialise the non-finite value {number} to strict JSON")
    return number


def cluster_record(cluster: Cluster) -> dict[str, object]:
    """A cluster as a JSON-ready dict (laser frame, metres, radians)."""
    return {
        "label": int(cluster.label),
        "centroid": [_number(cluster.centroid_laser_m[0]), _number(cluster.centroid_laser_m[1])],
        "nearest_m": _number(cluster.nearest_m),
        "n_points": cluster.n_points,
        "bearing_rad": _number(cluster.bearing_rad),
    }


def detection_record(detection: Detection) -> dict[str, object]:
    """A detection in the ``lcfusion detect --json`` schema."""
    return {
        "label": detection.label,
        "score": _number(detection.score),
        "probability": _number(detection.probability),
        "distance_m": _number(detection.distance_m),
        "bearing_rad": _number(detection.bearing_rad),
        "box_xyxy": detection.box.as_xyxy(),
        "proposals": [box.as_xyxy() for box in detection.proposals],
        "cluster": int(detection.cluster.label),
        "scheme": detection.scheme,
    }


def detections_record(detections: Sequence[Detection]) -> dict[str, object]:
    """``{"detections": [...]}``: the minimal ``detect --json`` document."""
    return {"detections": [detection_record(d) for d in detections]}


def frame_record(
    stamp_s: float,
    clusters: Sequence[Cluster],
    detections: Sequence[Detection],
    timing_ms: Mapping[str, float],
) -> dict[str, object]:
    """One frame: ``{"stamp", "clusters", "detections", "timing_ms"}`` (a ``.jsonl`` line)."""
    return {
        "stamp": _number(stamp_s),
        "clusters": [cluster_record(c) for c in clusters],
        "detections": [detection_record(d) for d in detections],
        "timing_ms": {stage: _number(ms) for stage, ms in timing_ms.items()},
    }
