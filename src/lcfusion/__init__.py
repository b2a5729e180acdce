"""lcfusion: detect objects by fusing a 2D laser scanner with a camera, and navigate among them.

The public API re-exported here is light: importing :mod:`lcfusion` pulls in numpy, scipy,
scikit-learn, OpenCV and pydantic, never torch, onnxruntime, rospy or mujoco.
"""

from __future__ import annotations

from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Detection,
    Extrinsic,
    LaserPoints,
    LaserScan,
    Pose2D,
    Prediction,
    ProjectionConvention,
    SensorFrame,
    Transform3D,
    Twist,
)
from lcfusion.errors import LcfusionError

__version__ = "0.1.0"

__all__ = [
    "BoxProposal",
    "CameraModel",
    "Cluster",
    "Detection",
    "Extrinsic",
    "LaserPoints",
    "LaserScan",
    "LcfusionError",
    "Pose2D",
    "Prediction",
    "ProjectionConvention",
    "SensorFrame",
    "Transform3D",
    "Twist",
    "__version__",
]
