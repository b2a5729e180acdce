"""lcfusion: detect objects by fusing a 2D laser scanner with a camera, and navigate among them.

The public API re-exported here is light: importing :mod:`lcfusion` pulls in numpy, scipy,
scikit-learn, OpenCV and pydantic, never torch, onnxruntime, rospy or mujoco (the classifier
factory imports its framework only when called).

Typical use::

    import lcfusion

    camera = lcfusion.load_camera_info("camera.yaml")
    extrinsic = lcfusion.load_extrinsic("extrinsic.yaml")
    pipeline = lcfusion.build_pipeline(camera, extrinsic)     # EfficientNet-Lite0, offline
    result = pipeline.detect(lcfusion.load_scan("scan.json"), lcfusion.load_image_rgb("i.png"))
"""

from __future__ import annotations

from lcfusion.adapters.classifiers import load_classifier
from lcfusion.adapters.formats.camera_info import load_camera_info, save_camera_info
from lcfusion.adapters.formats.extrinsic import load_extrinsic, save_extrinsic
from lcfusion.adapters.formats.image import load_image_rgb
from lcfusion.adapters.formats.scan_file import load_scan
from lcfusion.app.bootstrap import build_pipeline
from lcfusion.app.config import DetectorConfig, ModelConfig
from lcfusion.app.localisation import localise
from lcfusion.app.pipeline import DetectionPipeline, PipelineConfig
from lcfusion.core.clustering import ClusteringConfig, SelectionMode, select_clusters
from lcfusion.core.frames import FrameRecord, FrameResult, SensorFrame
from lcfusion.core.geometry import project_points, scan_to_points
from lcfusion.core.proposals import ProposalConfig, propose_boxes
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
    Transform3D,
    Twist,
)
from lcfusion.core.voting import VotingScheme, vote
from lcfusion.errors import LcfusionError

__version__ = "0.3.0.dev0"

__all__ = [
    "BoxProposal",
    "CameraModel",
    "Cluster",
    "ClusteringConfig",
    "Detection",
    "DetectionPipeline",
    "DetectorConfig",
    "Extrinsic",
    "FrameRecord",
    "FrameResult",
    "LaserPoints",
    "LaserScan",
    "LcfusionError",
    "ModelConfig",
    "PipelineConfig",
    "Pose2D",
    "Prediction",
    "ProjectionConvention",
    "ProposalConfig",
    "SelectionMode",
    "SensorFrame",
    "Transform3D",
    "Twist",
    "VotingScheme",
    "__version__",
    "build_pipeline",
    "load_camera_info",
    "load_classifier",
    "load_extrinsic",
    "load_image_rgb",
    "load_scan",
    "localise",
    "project_points",
    "propose_boxes",
    "save_camera_info",
    "save_extrinsic",
    "scan_to_points",
    "select_clusters",
    "vote",
]
