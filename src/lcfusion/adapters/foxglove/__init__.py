"""Foxglove: a run's inputs and results as an MCAP file of Foxglove's JSON messages.

* :mod:`~lcfusion.adapters.foxglove.messages` — lcfusion's values as Foxglove messages
  (SceneUpdate, ImageAnnotations, LaserScan, CompressedImage, PoseInFrame, FrameTransform);
* :mod:`~lcfusion.adapters.foxglove.schemas` — Foxglove's vendored JSON schemas;
* :mod:`~lcfusion.adapters.foxglove.mcap_results` — :class:`McapResultWriter`, the
  :class:`~lcfusion.core.ports.ResultRecorder` behind ``detect-bag --mcap`` and
  ``demo --mcap``.

Only this package imports ``mcap``.
"""

from __future__ import annotations

from lcfusion.adapters.foxglove.mcap_results import (
    ANNOTATED_IMAGE_TOPIC,
    DETECTIONS_TOPIC,
    IMAGE_ANNOTATIONS_TOPIC,
    IMAGE_TOPIC,
    ODOM_FRAME,
    POSE_TOPIC,
    SCAN_TOPIC,
    TF_TOPIC,
    McapResultWriter,
)
from lcfusion.adapters.foxglove.schemas import SCHEMA_NAMES, schema_bytes, schema_document

__all__ = [
    "ANNOTATED_IMAGE_TOPIC",
    "DETECTIONS_TOPIC",
    "IMAGE_ANNOTATIONS_TOPIC",
    "IMAGE_TOPIC",
    "ODOM_FRAME",
    "POSE_TOPIC",
    "SCAN_TOPIC",
    "SCHEMA_NAMES",
    "TF_TOPIC",
    "McapResultWriter",
    "schema_bytes",
    "schema_document",
]
