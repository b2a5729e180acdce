"""What is really in a scene at one camera frame: the ground truth detections are scored against.

A simulator (or any source that knows its world) describes every object of one frame with an
:class:`ObjectTruth`; a frame's objects form a :class:`FrameTruth`, stamped like the frame it
belongs to. Frames and units: positions and footprints are in the **laser frame** (X forward,
Y left, metres, the scan plane), bearings in radians counter-clockwise from the laser's X;
boxes in image pixels of the camera (x1, y1 exclusive, like
:class:`~lcfusion.core.types.BoxProposal`).

``label`` is the ImageNet class name a perfect recogniser would report, or :data:`NO_LABEL`
for a distractor (an object no class describes, e.g. a plain carton): detections on a
distractor are false alarms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lcfusion.core.frames import SensorFrame
from lcfusion.core.types import FloatArray, Pose2D
from lcfusion.errors import EvaluationError

__all__ = ["NO_LABEL", "FrameTruth", "ObjectTruth", "TruthFrame", "footprint_distance_m"]

#: The label of a distractor: an object that carries no ImageNet class.
NO_LABEL = "none"


def footprint_distance_m(footprint_m: FloatArray, x_m: float, y_m: float) -> float:
    """Distance from (x, y) to a convex polygon footprint (K×2, either winding), metres; 0 inside.

    The polygon is closed implicitly (the last vertex joins the first).
    """
    point = np.array([x_m, y_m], dtype=np.float64)
    start = footprint_m
    end = np.roll(footprint_m, -1, axis=0)
    edge = end - start
    length2 = np.einsum("ij,ij->i", edge, edge)
    t = np.clip(np.einsum("ij,ij->i", point - start, edge) / np.maximum(length2, 1e-18), 0.0, 1.0)
    nearest = start + t[:, None] * edge
    outside_dist = float(np.min(np.hypot(*(point - nearest).T)))
    cross = edge[:, 0] * (point[1] - start[:, 1]) - edge[:, 1] * (point[0] - start[:, 0])
    inside = bool(np.all(cross >= -1e-12) or np.all(cross <= 1e-12))
    return 0.0 if inside else outside_dist


@dataclass(frozen=True, eq=False)
class ObjectTruth:
    """One object of a scene as it really is at one frame.

    Attributes:
        object_id: stable id of the object within its scene (e.g. ``"object_0"``).
        label: the true class name, or :data:`NO_LABEL` for a distractor.
        position_laser_m: (x, y) centre of the footprint, laser frame, metres.
        footprint_laser_m: (K, 2) convex polygon of the floor footprint, laser frame, metres
            (a cylinder's is a regular polygon inscribed in its circle).
        range_m: nearest distance from the laser's origin to the footprint, metres (the range
            a perfect laser would report for it).
        bearing_span_rad: (smallest, largest) bearing of the footprint seen from the laser,
            radians.
        in_view: whether any pixel of the object, occluded or not, falls in the image.
        in_frame_fraction: share of the object's unoccluded silhouette that lies in the image
            (1 when wholly in frame, 0 when out of view).
        visible_fraction: share of its in-image silhouette not hidden by other things
            (1 − occlusion; 0 when out of view or wholly hidden).
        visible_pixels: pixels of the rendered image that show the object.
        box_xyxy: extent of the visible pixels (x0, y0, x1, y1; x1, y1 exclusive), or ``None``
            when no pixel shows it.
        laser_beams: beams of the frame's scan whose first hit is this object.
    """

    object_id: str
    label: str
    position_laser_m: tuple[float, float]
    footprint_laser_m: FloatArray
    range_m: float
    bearing_span_rad: tuple[float, float]
    in_view: bool
    in_frame_fraction: float
    visible_fraction: float
    visible_pixels: int
    box_xyxy: tuple[int, int, int, int] | None
    laser_beams: int

    def __post_init__(self) -> None:
        footprint = np.asarray(self.footprint_laser_m, dtype=np.float64)
        if footprint.ndim != 2 or footprint.shape[1] != 2 or footprint.shape[0] < 3:
            msg = f"object {self.object_id!r}: footprint must be (K>=3, 2), got {footprint.shape}"
            raise EvaluationError(msg)
        if not np.all(np.isfinite(footprint)):
            raise EvaluationError(f"object {self.object_id!r}: footprint must be finite")
        for name in ("in_frame_fraction", "visible_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise EvaluationError(f"object {self.object_id!r}: {name} {value} not in [0, 1]")
        footprint.setflags(write=False)
        object.__setattr__(self, "footprint_laser_m", footprint)

    @property
    def bearing_rad(self) -> float:
        """Middle of the bearing span, radians: the bearing of the object's visible width."""
        low, high = self.bearing_span_rad
        return (low + high) / 2.0

    @property
    def is_distractor(self) -> bool:
        """Whether the object carries no class (:data:`NO_LABEL`)."""
        return self.label == NO_LABEL

    def distance_to_m(self, x_m: float, y_m: float) -> float:
        """Distance from a laser-frame point to this object's footprint, metres (0 inside)."""
        return footprint_distance_m(self.footprint_laser_m, x_m, y_m)


@dataclass(frozen=True, eq=False)
class FrameTruth:
    """Every object of a scene at one camera frame.

    Attributes:
        stamp_s: the frame's stamp, seconds (that of the scan and image it describes).
        pose: the robot's true pose in the world frame, or ``None`` when unknown.
        objects: the scene's objects, in view or not.
    """

    stamp_s: float
    objects: tuple[ObjectTruth, ...] = ()
    pose: Pose2D | None = None
    scene: str = field(default="")

    def __post_init__(self) -> None:
        if not math.isfinite(self.stamp_s):
            raise EvaluationError(f"frame truth stamp must be finite, got {self.stamp_s}")
        ids = [obj.object_id for obj in self.objects]
        if len(set(ids)) != len(ids):
            raise EvaluationError(f"frame truth at {self.stamp_s} s repeats an object id: {ids}")


@dataclass(frozen=True, eq=False)
class TruthFrame:
    """A sensor frame (scan and image) with the ground truth of the same instant.

    Attributes:
        frame: what the detector sees (with ``image``, ``camera`` and ``extrinsic`` set).
        truth: what is really there, stamped like ``frame``.
        period_s: the time this frame stands for, seconds (the camera period).
    """

    frame: SensorFrame
    truth: FrameTruth
    period_s: float
