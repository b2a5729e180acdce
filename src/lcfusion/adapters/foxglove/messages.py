"""lcfusion's values as Foxglove messages: JSON-ready dicts following Foxglove's JSON schemas.

One function per message type (the schemas are vendored in ``lcfusion/data/foxglove``, see
:mod:`lcfusion.adapters.foxglove.schemas`). Times are ``{"sec", "nsec"}`` objects of a stamp in
seconds; lengths are metres, angles radians, pixel coordinates pixels from the image's
top-left corner; colours are RGBA in [0, 1].

* :func:`scene_update` — a frame's clusters and detections as cubes with text labels, in the
  laser frame (``foxglove.SceneUpdate``);
* :func:`image_annotations` — each detection's chosen box and label on the image
  (``foxglove.ImageAnnotations``);
* :func:`laser_scan`, :func:`compressed_image`, :func:`pose_in_frame` and
  :func:`frame_transform` — the inputs: scan, image, odometry pose and the frames' tree.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence

import numpy as np

from lcfusion.adapters.formats.image import ImageFormat, encode_image_rgb
from lcfusion.adapters.render.style import RGB, WHITE, cluster_colour
from lcfusion.core.frames import FrameResult
from lcfusion.core.geometry import valid_beam_mask
from lcfusion.core.types import (
    Cluster,
    Detection,
    FloatArray,
    LaserScan,
    Pose2D,
    Transform3D,
    UInt8Image,
)
from lcfusion.errors import FormatError

__all__ = [
    "BOX_HEIGHT_M",
    "FoxgloveMessage",
    "compressed_image",
    "entity_id",
    "frame_transform",
    "image_annotations",
    "laser_scan",
    "nanoseconds",
    "pose_in_frame",
    "scene_update",
    "timestamp",
]

#: A message as JSON-ready data (what ``json.dumps`` writes).
FoxgloveMessage = dict[str, object]

#: Height of every cluster's cube, metres, centred on the scan plane (a 2D laser measures no
#: height; half a metre makes a floor-standing object of the thesis' size visible).
BOX_HEIGHT_M = 0.5
#: Smallest cube side, metres (a one-point cluster has zero width).
_MIN_SIDE_M = 0.05
#: Where an entity's label floats above its cube's top, metres.
_LABEL_GAP_M = 0.15
#: ``foxglove.SceneEntityDeletionType.ALL`` and ``foxglove.PointsAnnotationType.LINE_LOOP``.
_DELETE_ALL = 1
_LINE_LOOP = 2
_IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
_FONT_PX = 14.0


def nanoseconds(stamp_s: float) -> int:
    """A stamp in seconds as whole nanoseconds (nearest), the MCAP log-time unit.

    Raises:
        FormatError: the stamp is negative or not finite (MCAP and Foxglove times are
            unsigned).
    """
    if not math.isfinite(stamp_s) or stamp_s < 0.0:
        raise FormatError(f"Foxglove and MCAP times must be finite and >= 0 s, got {stamp_s}")
    return round(stamp_s * 1e9)


def timestamp(stamp_s: float) -> dict[str, int]:
    """A stamp in seconds as Foxglove's ``time``: ``{"sec": s, "nsec": ns}``, ns < 10⁹.

    Raises:
        FormatError: the stamp is negative or not finite.
    """
    sec, nsec = divmod(nanoseconds(stamp_s), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration(seconds: float) -> dict[str, int]:
    sec, nsec = divmod(round(seconds * 1e9), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _vector(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _pose(position: Sequence[float], xyzw: Sequence[float] | FloatArray) -> dict[str, object]:
    x, y, z, w = (float(v) for v in xyzw)
    return {"position": _vector(*position), "orientation": {"x": x, "y": y, "z": z, "w": w}}


def _colour(rgb: RGB, alpha: float) -> dict[str, float]:
    r, g, b = rgb
    return {"r": r / 255.0, "g": g / 255.0, "b": b / 255.0, "a": alpha}


def entity_id(cluster_label: int) -> str:
    """The SceneEntity id of the cluster numbered ``cluster_label`` in its frame.

    Clusters are numbered per scan (nearest first), so the id names a place in the frame, not
    an object over time. This is the seam for tracking: once records carry a track id, the id
    becomes ``track-<id>`` for tracked objects, so that an object keeps one entity across
    frames.
    """
    return f"cluster-{cluster_label}"


def _entity(
    cluster: Cluster,
    detection: Detection | None,
    frame_id: str,
    time: dict[str, int],
    lifetime_s: float,
) -> FoxgloveMessage:
    """One cluster as a cube at its centroid with its label above (detection or number)."""
    side = max(float(cluster.width_m), _MIN_SIDE_M)
    x, y, z = (float(v) for v in cluster.centroid_laser_m)
    metadata = [{"key": "cluster", "value": str(cluster.label)}]
    if detection is None:
        text, alpha = f"cluster {cluster.label}", 0.3
    else:
        text, alpha = f"{detection.label} {detection.score:.2f}", 0.7
        metadata += [
            {"key": "label", "value": detection.label},
            {"key": "score", "value": f"{detection.score:.4f}"},
        ]
    cube = {
        "pose": _pose((x, y, z), _IDENTITY_XYZW),
        "size": _vector(side, side, BOX_HEIGHT_M),
        "color": _colour(cluster_colour(cluster.label), alpha),
    }
    label = {
        "pose": _pose((x, y, z + BOX_HEIGHT_M / 2.0 + _LABEL_GAP_M), _IDENTITY_XYZW),
        "billboard": True,
        "font_size": _FONT_PX,
        "scale_invariant": True,
        "color": _colour(WHITE, 1.0),
        "text": text,
    }
    return {
        "timestamp": time,
        "frame_id": frame_id,
        "id": entity_id(cluster.label),
        "lifetime": _duration(lifetime_s),
        # The entity stays where the laser saw it while the robot drives on.
        "frame_locked": False,
        "metadata": metadata,
        "arrows": [],
        "cubes": [cube],
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": [label],
        "models": [],
    }


def scene_update(result: FrameResult, frame_id: str, lifetime_s: float) -> FoxgloveMessage:
    """A ``foxglove.SceneUpdate`` of one frame: an entity per cluster, in ``frame_id``.

    Each cluster (nearest first, then any detection's cluster missing from
    ``result.clusters``) becomes a cube at its centroid (laser frame, metres), ``width_m``
    wide and deep and :data:`BOX_HEIGHT_M` tall, centred on the scan plane, in its palette
    colour; its text is ``"<label> <score>"`` when a detection belongs to it, else
    ``"cluster <n>"``. Metadata: ``cluster`` (its number), and ``label`` and ``score`` for a
    detection. The update first deletes every entity older than the frame, so clusters of
    the previous frame disappear at once; ``lifetime_s`` (seconds) removes the last frame's
    entities when no update follows.
    """
    time = timestamp(result.stamp_s)
    clusters = {cluster.label: cluster for cluster in result.clusters}
    detections = {detection.cluster.label: detection for detection in result.detections}
    for label, detection in detections.items():
        clusters.setdefault(label, detection.cluster)
    return {
        "deletions": [{"timestamp": time, "type": _DELETE_ALL, "id": ""}],
        "entities": [
            _entity(cluster, detections.get(label), frame_id, time, lifetime_s)
            for label, cluster in clusters.items()
        ],
    }


def image_annotations(detections: Sequence[Detection], stamp_s: float) -> FoxgloveMessage:
    """A ``foxglove.ImageAnnotations`` of the image stamped ``stamp_s`` (seconds).

    Each detection's chosen box is a closed polyline (``LINE_LOOP``) through its corners
    (x0, y0), (x1, y0), (x1, y1), (x0, y1), pixels, in its cluster's palette colour, with the
    text ``"<label> <score>"`` on that colour at its top-left corner.
    """
    time = timestamp(stamp_s)
    points: list[FoxgloveMessage] = []
    texts: list[FoxgloveMessage] = []
    for detection in detections:
        x0, y0, x1, y1 = (float(v) for v in detection.box.as_xyxy())
        colour = cluster_colour(detection.cluster.label)
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        points.append(
            {
                "timestamp": time,
                "type": _LINE_LOOP,
                "points": [{"x": x, "y": y} for x, y in corners],
                "outline_color": _colour(colour, 1.0),
                "outline_colors": [],
                "fill_color": _colour(colour, 0.0),
                "thickness": 3.0,
            }
        )
        texts.append(
            {
                "timestamp": time,
                "position": {"x": x0, "y": y0},
                "text": f"{detection.label} {detection.score:.2f}",
                "font_size": _FONT_PX,
                "text_color": _colour(WHITE, 1.0),
                "background_color": _colour(colour, 1.0),
            }
        )
    return {"circles": [], "points": points, "texts": texts}


def laser_scan(scan: LaserScan) -> FoxgloveMessage:
    """A ``foxglove.LaserScan`` of ``scan`` in its own frame: every beam's range in metres,
    from ``start_angle`` (beam 0) to ``end_angle`` (the last beam), radians.

    Beams lcfusion drops (NaN, ±inf, outside [range_min, range_max]:
    :func:`~lcfusion.core.geometry.valid_beam_mask`) are written as 0 m, and non-finite
    intensities as 0: JSON has no NaN or infinity (Foxglove's parser rejects those tokens) and
    ``foxglove.LaserScan`` has no range limits, so a dropped beam shows as a point at the
    sensor rather than spoiling the whole message.
    """
    ranges = np.where(valid_beam_mask(scan), scan.ranges_m, 0.0)
    intensities = (
        []
        if scan.intensities is None
        else np.nan_to_num(scan.intensities, nan=0.0, posinf=0.0, neginf=0.0).tolist()
    )
    return {
        "timestamp": timestamp(scan.stamp_s),
        "frame_id": scan.frame_id,
        "pose": _pose((0.0, 0.0, 0.0), _IDENTITY_XYZW),
        "start_angle": float(scan.angle_min_rad),
        "end_angle": float(scan.angle_max_rad),
        "ranges": ranges.tolist(),
        "intensities": intensities,
    }


def compressed_image(
    image: UInt8Image, stamp_s: float, frame_id: str, fmt: ImageFormat = "jpeg"
) -> FoxgloveMessage:
    """A ``foxglove.CompressedImage``: an RGB uint8 H×W×3 array encoded as ``fmt``, base64.

    Raises:
        ImageError: the array is not RGB uint8, or OpenCV cannot encode it.
    """
    return {
        "timestamp": timestamp(stamp_s),
        "frame_id": frame_id,
        "data": base64.b64encode(encode_image_rgb(image, fmt)).decode("ascii"),
        "format": fmt,
    }


def frame_transform(transform: Transform3D, stamp_s: float) -> FoxgloveMessage:
    """A ``foxglove.FrameTransform``: ``transform`` (``p_target = R · p_source + t``) places
    its ``source`` frame in its ``target`` frame, so ``target`` is the parent and ``source``
    the child; translation metres, rotation a unit quaternion."""
    x, y, z, w = (float(v) for v in transform.as_quaternion())
    return {
        "timestamp": timestamp(stamp_s),
        "parent_frame_id": transform.target,
        "child_frame_id": transform.source,
        "translation": _vector(*transform.translation_m),
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


def pose_in_frame(pose: Pose2D, stamp_s: float, frame_id: str) -> FoxgloveMessage:
    """A ``foxglove.PoseInFrame``: the planar pose (x, y metres, yaw radians) in ``frame_id``."""
    quaternion = pose.as_transform("base", frame_id).as_quaternion()
    return {
        "timestamp": timestamp(stamp_s),
        "frame_id": frame_id,
        "pose": _pose((pose.x_m, pose.y_m, 0.0), quaternion),
    }
