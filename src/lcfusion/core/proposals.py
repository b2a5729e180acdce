"""Box proposals: from a cluster's pixel span to N image boxes of increasing height.

The laser fixes a box's horizontal extent (the cluster's pixel span, widened by a margin);
it says nothing about the object's height, so N boxes of increasing height are proposed and
recognition votes among them.

Vertical placement (``ProposalConfig.anchor``):

* ``"floor"`` (default) — every box stands on the floor line below the object. The floor
  below each cluster point lies ``laser_height_m`` under the scan plane; those floor points
  are moved into the camera frame and projected, and the lowest of their rows is the boxes'
  bottom edge. Boxes grow upward from it.
* ``"scan_line"`` — every box is centred on the row where the scan plane meets the object
  (the median row of the cluster's projected points); use it when the laser height is unknown.

Heights (``ProposalConfig.heights``, one per box, increasing) are read in ``height_unit``:
``"px"`` pixels; ``"m"`` metres, converted with the cluster's depth along the viewing axis
(h_px = fy·h_m / depth); ``"width"`` multiples of the box's pixel width.
"""

from __future__ import annotations

import itertools
import math
from functools import lru_cache
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from lcfusion.core.box_refinement import RefinementConfig
from lcfusion.core.geometry import (
    MIN_DEPTH_M,
    is_undistorted_pinhole,
    pinhole_intrinsics,
    project_points,
    undistorted_rows,
)
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    ProjectionConvention,
    Transform3D,
)
from lcfusion.errors import ProposalError

__all__ = ["ProposalConfig", "floor_row", "propose_boxes"]


class ProposalConfig(BaseModel):
    """Settings of the box proposals (see the module docstring for the placement rule).

    Attributes:
        mode: ``"refined"`` (default) — one box fitted to the object from the laser and the
            image is reported (:mod:`lcfusion.core.box_refinement`, applied by the pipeline,
            which has the image), the label still voted among the boxes below, which are
            also the reported box's fallback when refinement finds none; ``"thesis"`` — the
            boxes below, voted among, the winner reported.
        heights: box heights in ``height_unit``, strictly increasing, one per box.
        height_unit: ``"m"``, ``"px"`` or ``"width"``.
        anchor: ``"floor"`` or ``"scan_line"``.
        laser_height_m: height of the scan plane above the floor, metres (``"floor"`` only).
        margin_frac: each side of the pixel span is widened by this fraction of its width.
        min_width_px: boxes narrower than this are widened symmetrically to it, pixels.
        refinement: settings of the refined box (``mode: refined``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["thesis", "refined"] = "refined"
    heights: tuple[float, ...] = (1.0, 1.5, 2.0)
    height_unit: Literal["m", "px", "width"] = "width"
    anchor: Literal["floor", "scan_line"] = "floor"
    laser_height_m: float = Field(default=0.3, ge=0.0)
    margin_frac: float = Field(default=0.05, ge=0.0)
    min_width_px: int = Field(default=8, ge=1)
    refinement: RefinementConfig = RefinementConfig()

    @field_validator("heights")
    @classmethod
    def _increasing_positive(cls, heights: tuple[float, ...]) -> tuple[float, ...]:
        if not heights:
            raise ValueError("at least one box height is needed")
        if any(not (h > 0.0 and math.isfinite(h)) for h in heights):
            raise ValueError(f"box heights must be positive and finite, got {heights}")
        if any(b <= a for a, b in itertools.pairwise(heights)):
            raise ValueError(f"box heights must increase strictly, got {heights}")
        return heights

    @property
    def n_boxes(self) -> int:
        """Number of boxes proposed per cluster."""
        return len(self.heights)


@lru_cache(maxsize=32)
def _floor_offset(transform: Transform3D, laser_height_m: float) -> FloatArray:
    """t − h·R·ẑ, metres, camera frame: added to R·p it gives the floor point below p.

    Cached per transform (immutable, hashed by identity) and height; read-only.
    """
    offset: FloatArray = transform.translation_m - laser_height_m * transform.rotation[:, 2]
    offset.setflags(write=False)
    return offset


#: Up to this many points the floor row is computed in Python floats: the same operations
#: as :func:`~lcfusion.core.geometry.undistorted_rows` on each point (so the same row, bit
#: for bit) at a fraction of a dozen numpy calls' cost on a few tens of values.
_FEW_POINTS = 48


def _floor_row_of_few(
    points_laser_m: FloatArray, offset: FloatArray, camera: CameraModel, convention: str
) -> float | None:
    """:func:`floor_row` for a translation-only extrinsic and an undistorted camera."""
    ox, oy, oz = offset.tolist()
    _, fy, _, cy = pinhole_intrinsics(camera)
    rows: list[float] = []
    if convention == ProjectionConvention.THESIS:
        shift = camera.height_px - 2.0 * cy
        for x, _, z in points_laser_m.tolist():
            depth = x + ox
            if depth > MIN_DEPTH_M:
                rows.append(-(z + oz) * (1.0 / depth) * fy + cy + shift)
    else:
        for _, y, z in points_laser_m.tolist():
            depth = z + oz
            if depth > MIN_DEPTH_M:
                rows.append((y + oy) * (1.0 / depth) * fy + cy)
    return max(rows) if rows else None


def floor_row(
    cluster: Cluster, camera: CameraModel, extrinsic: Extrinsic, laser_height_m: float
) -> float | None:
    """Image row (pixels) of the floor line below the cluster, or ``None`` if not in front.

    The floor point below each cluster point (``laser_height_m`` under it, laser frame) is
    projected; the largest row (the lowest in the image) is returned. The floor points are
    computed as R·(p − h·ẑ) + t = R·p + (t − h·R·ẑ), equal up to float rounding.
    """
    transform = extrinsic.laser_to_camera
    offset = _floor_offset(transform, laser_height_m)
    points = cluster.points_laser_m
    if (
        transform.translation_only
        and points.shape[0] <= _FEW_POINTS
        and is_undistorted_pinhole(camera)
    ):
        return _floor_row_of_few(points, offset, camera, extrinsic.convention)
    if transform.translation_only:
        floor_camera = cluster.points_laser_m + offset
    else:
        floor_camera = cluster.points_laser_m @ transform.rotation.T + offset
    fast = undistorted_rows(floor_camera, camera, extrinsic.convention)
    if fast is None:
        projection = project_points(floor_camera, camera, extrinsic.convention)
        rows = projection.uv_px[projection.in_front, 1]
    else:
        rows, front = fast
        if np.count_nonzero(front) < front.size:
            rows = rows[front]
    return float(np.max(rows)) if rows.size else None


def _heights_px(
    cluster: Cluster, camera: CameraModel, config: ProposalConfig, box_width: float
) -> list[float]:
    """The boxes' heights in pixels (see :class:`ProposalConfig`'s ``height_unit``)."""
    if config.height_unit == "px":
        return list(config.heights)
    if config.height_unit == "width":
        return [h * box_width for h in config.heights]
    depth = cluster.depth_m
    if depth is None or depth <= 0.0:
        raise ProposalError(
            f"metric box heights need the cluster's depth, cluster {cluster.label} has none"
        )
    return [camera.fy * h / depth for h in config.heights]


def propose_boxes(
    cluster: Cluster,
    camera: CameraModel,
    extrinsic: Extrinsic,
    config: ProposalConfig | None = None,
) -> list[BoxProposal]:
    """Propose ``config.n_boxes`` boxes of increasing height for one cluster.

    Returns an empty list when the cluster has no pixel span (not in view). Boxes are clamped
    to the image; a box that clamping leaves empty is dropped.

    Raises:
        ProposalError: for metric heights when the cluster's depth is unknown.
    """
    config = config or ProposalConfig()
    if cluster.pixel_span_u is None:
        return []
    u_min, u_max = cluster.pixel_span_u
    width = max(u_max - u_min, 0.0)
    margin = config.margin_frac * width
    left, right = u_min - margin, u_max + margin
    if right - left < config.min_width_px:
        centre = 0.5 * (left + right)
        left, right = centre - config.min_width_px / 2, centre + config.min_width_px / 2
    box_width = right - left

    heights_px = _heights_px(cluster, camera, config, box_width)
    if config.anchor == "floor":
        floor = floor_row(cluster, camera, extrinsic, config.laser_height_m)
        if floor is None:
            return []
        spans = [(floor - h, floor) for h in heights_px]
    else:
        centre = cluster.pixel_v if cluster.pixel_v is not None else camera.cy
        spans = [(centre - h / 2, centre + h / 2) for h in heights_px]

    # Python min/max, not np.clip: a numpy call per scalar costs more than the rest here.
    x0 = min(max(math.floor(left + 0.5), 0), camera.width_px)
    x1 = min(max(math.ceil(right + 0.5), 0), camera.width_px)
    boxes: list[BoxProposal] = []
    if x1 <= x0:
        return boxes
    height_px, label, new = camera.height_px, cluster.label, object.__new__
    for index, (top, low) in enumerate(spans):
        y0 = min(max(math.floor(top + 0.5), 0), height_px)
        y1 = min(max(math.ceil(low + 0.5), 0), height_px)
        if y1 > y0:
            # Set at once: the frozen dataclass' per-field __setattr__ calls skipped
            # (BoxProposal has no __post_init__; these are checked integers).
            box = new(BoxProposal)
            object.__setattr__(
                box,
                "__dict__",
                {"x0": x0, "y0": y0, "x1": x1, "y1": y1, "cluster_label": label, "index": index},
            )
            boxes.append(box)
    return boxes
