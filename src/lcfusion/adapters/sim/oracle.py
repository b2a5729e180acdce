"""A perfect recogniser for the 2D kinematic simulator: ground-truth labels on laser clusters.

:class:`OracleDetector` stands in for the camera and classifier in the 2D simulation
(``lcfusion navigate-2d``), so that missions there stop at objects of interest as they would
with a perfect recogniser, on the clusters the laser really produces.
"""

from __future__ import annotations

import math

import numpy as np

from lcfusion.adapters.sim.kinematic2d import Kinematic2DSim, LabelledObject
from lcfusion.core.clustering import ClusteringConfig, localise
from lcfusion.core.frames import FrameResult, SensorFrame
from lcfusion.core.types import BoxProposal, Detection, Pose2D

__all__ = ["OracleDetector"]

#: The oracle puts an object on a laser cluster whose centroid lies within the object's
#: radius plus this margin of its centre, metres.
_ORACLE_MATCH_M = 0.2


class OracleDetector:
    """A perfect recogniser for a :class:`Kinematic2DSim` (the ``FrameDetector`` port).

    Every labelled object that lies in the virtual camera's field of view and range and is
    not hidden behind another obstacle is reported with its true label, on the laser cluster
    that the scan really has there (the frame's scan clustered with ``clustering``; an object
    the laser does not resolve into a cluster is not reported). The 2D simulator has no
    camera, so a detection's box is empty (0×0 at the origin) and it has no proposals.

    Args:
        sim: the simulator whose world and true pose are used.
        fov_deg: horizontal field of view of the (virtual) camera, degrees, centred ahead.
        max_range_m: farthest detectable object surface, metres.
        score: the score every detection carries.
        clustering: the DBSCAN settings of the laser clusters.
    """

    def __init__(
        self,
        sim: Kinematic2DSim,
        fov_deg: float = 60.0,
        max_range_m: float = 4.0,
        score: float = 1.0,
        clustering: ClusteringConfig | None = None,
    ) -> None:
        self.sim = sim
        self.half_fov_rad = math.radians(fov_deg) / 2.0
        self.max_range_m = max_range_m
        self.score = score
        self.clustering = clustering if clustering is not None else ClusteringConfig()

    def _visible(self, pose: Pose2D) -> list[LabelledObject]:
        visible: list[LabelledObject] = []
        for obj in self.sim.world.objects:
            dx, dy = obj.x_m - pose.x_m, obj.y_m - pose.y_m
            centre = math.hypot(dx, dy)
            bearing = math.atan2(dy, dx) - pose.theta_rad
            bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
            distance = centre - obj.radius_m
            if abs(bearing) > self.half_fov_rad or distance > self.max_range_m:
                continue
            seen = self.sim.world.cast_rays(
                np.array([pose.x_m, pose.y_m]), np.array([pose.theta_rad + bearing]), centre
            )[0]
            if seen >= distance - 0.05:
                visible.append(obj)
        return visible

    def __call__(self, frame: SensorFrame, /) -> FrameResult:
        """The detections of ``frame`` (seen from its ground-truth pose, else the sim's)."""
        pose = frame.ground_truth if frame.ground_truth is not None else self.sim.pose
        clusters = localise(frame.scan, config=self.clustering)
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        detections: list[Detection] = []
        for obj in self._visible(pose):
            dx, dy = obj.x_m - pose.x_m, obj.y_m - pose.y_m
            # The object's centre in the laser frame (the laser sits offset_x_m ahead).
            x, y = c * dx + s * dy - self.sim.laser.offset_x_m, -s * dx + c * dy
            near = [
                k
                for k in clusters
                if math.hypot(k.centroid_laser_m[0] - x, k.centroid_laser_m[1] - y)
                <= obj.radius_m + _ORACLE_MATCH_M
            ]
            if not near:
                continue
            cluster = min(
                near, key=lambda k: math.hypot(k.centroid_laser_m[0] - x, k.centroid_laser_m[1] - y)
            )
            detections.append(
                Detection(
                    label=obj.label,
                    score=self.score,
                    box=BoxProposal(0, 0, 0, 0, cluster_label=cluster.label),
                    proposals=(),
                    distance_m=cluster.nearest_m,
                    bearing_rad=cluster.bearing_rad,
                    cluster=cluster,
                    scheme="oracle",
                    probability=self.score,
                )
            )
        return FrameResult(frame.stamp_s, clusters, [d.cluster for d in detections], detections)
