"""JSON records of clusters, detections and frames: the one place their schema lives.

``detect --json``, ``detections.json``, every ``detections.jsonl`` (``detect-bag``, ``demo``)
and the ROS node's ``~detections`` topic carry these records, so every output of lcfusion
reads the same.

Schema (every number a JSON number, never NaN; laser frame, metres, radians, pixels)::

    record    = frame + {"image_stamp": float | null,  # the paired image's stamp, seconds
                         "index": int,               # numbered runs (bag runs) only
                         "frame": str | null,        # numbered runs only: the picture file
                         "pose": [x, y, theta],      # when the odometry pose is known
                         "latency_ms": float,        # live runs, when the arrival is known
                         "tracks": [{"id", "position": [x, y], "velocity": [vx, vy], "frame",
                                     "label", "label_confidence", "age"}]}  # when tracking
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
                 "scheme": "cumulative" | "simple",
                 "track_id": int,                    # when tracking: its confirmed track
                 "track_label": str | null}          # and that track's voted label

A track's ``position`` and ``velocity`` are in its ``frame`` (metres, m/s): ``odom`` when the
run knows the robot's pose (the demo, the live node with odometry), else the laser's frame.

Ground truth (``ground_truth.jsonl`` of ``lcfusion eval``, one line per camera frame, the
stamps those of the frame's scan and image in ``detections*.jsonl``)::

    truth     = {"stamp": float, "scene": str,
                 "pose": [x, y, theta] | null,       # true robot pose, world frame
                 "objects": [object, ...]}
    object    = {"id": str, "label": str,            # ImageNet class, or "none" (distractor)
                 "position": [x, y],                 # footprint centre, laser frame, metres
                 "footprint": [[x, y], ...],         # convex polygon, laser frame, metres
                 "range_m": float,                   # nearest range from the laser
                 "bearing_rad": float,               # middle of the bearing span
                 "bearing_span_rad": [min, max],
                 "in_view": bool,
                 "in_frame_fraction": float,         # silhouette share inside the image
                 "visible_fraction": float,          # in-image silhouette share unoccluded
                 "visible_pixels": int,
                 "box_xyxy": [x0, y0, x1, y1] | null,   # visible pixels' extent
                 "laser_beams": int}                 # beams whose first hit it is
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

from lcfusion.core.frames import FrameRecord, FrameResult
from lcfusion.core.ground_truth import FrameTruth, ObjectTruth
from lcfusion.core.types import Cluster, Detection
from lcfusion.errors import FormatError

if TYPE_CHECKING:
    from lcfusion.core.tracking import Track

__all__ = [
    "cluster_record",
    "detection_record",
    "frame_json",
    "frame_record",
    "record_document",
    "truth_record",
]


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
    """A detection in the ``lcfusion detect --json`` schema (``track_id`` and ``track_label``
    when tracked)."""
    document: dict[str, object] = {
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
    if detection.track_id is not None:
        document["track_id"] = detection.track_id
        document["track_label"] = detection.track_label
    return document


def frame_record(result: FrameResult) -> dict[str, object]:
    """One frame's result: ``{"stamp", "clusters", "detections", "timing_ms"}``."""
    return {
        "stamp": _number(result.stamp_s),
        "clusters": [cluster_record(c) for c in result.clusters],
        "detections": [detection_record(d) for d in result.detections],
        "timing_ms": {stage: _number(ms) for stage, ms in result.timing_ms.items()},
    }


def frame_json(result: FrameResult, indent: int | None = None) -> str:
    """:func:`frame_record` as strict JSON text (no NaN or infinity)."""
    return json.dumps(frame_record(result), indent=indent, allow_nan=False)


def record_document(record: FrameRecord) -> dict[str, object]:
    """A :class:`FrameRecord` as one ``detections.jsonl`` object (see the module docstring)."""
    document = frame_record(record.result)
    document["image_stamp"] = (
        None if record.image_stamp_s is None else _number(record.image_stamp_s)
    )
    if record.index is not None:
        document["index"] = record.index
        document["frame"] = record.frame_file
    if record.pose is not None:
        pose = record.pose
        document["pose"] = [_number(pose.x_m), _number(pose.y_m), _number(pose.theta_rad)]
    if record.latency_ms is not None:
        document["latency_ms"] = _number(record.latency_ms)
    if record.tracks is not None:
        document["tracks"] = [_track_record(track) for track in record.tracks]
    return document


def _track_record(track: Track) -> dict[str, object]:
    """A confirmed track as ``detections.jsonl`` writes it (interface contract)."""
    return {
        "id": track.id,
        "position": [_number(v) for v in track.position_m],
        "velocity": [_number(v) for v in track.velocity_mps],
        "frame": track.frame,
        "label": track.label,
        "label_confidence": _number(track.label_confidence),
        "age": track.age,
    }


def _object_record(obj: ObjectTruth) -> dict[str, object]:
    return {
        "id": obj.object_id,
        "label": obj.label,
        "position": [_number(obj.position_laser_m[0]), _number(obj.position_laser_m[1])],
        "footprint": [[_number(x), _number(y)] for x, y in obj.footprint_laser_m],
        "range_m": _number(obj.range_m),
        "bearing_rad": _number(obj.bearing_rad),
        "bearing_span_rad": [_number(obj.bearing_span_rad[0]), _number(obj.bearing_span_rad[1])],
        "in_view": obj.in_view,
        "in_frame_fraction": _number(obj.in_frame_fraction),
        "visible_fraction": _number(obj.visible_fraction),
        "visible_pixels": int(obj.visible_pixels),
        "box_xyxy": None if obj.box_xyxy is None else [int(v) for v in obj.box_xyxy],
        "laser_beams": int(obj.laser_beams),
    }


def truth_record(truth: FrameTruth) -> dict[str, object]:
    """One frame's ground truth as a ``ground_truth.jsonl`` object (module docstring)."""
    pose = truth.pose
    return {
        "stamp": _number(truth.stamp_s),
        "scene": truth.scene,
        "pose": None
        if pose is None
        else [_number(pose.x_m), _number(pose.y_m), _number(pose.theta_rad)],
        "objects": [_object_record(obj) for obj in truth.objects],
    }
