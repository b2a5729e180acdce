"""Box refinement: one box that fits the object, from the laser's geometry and the image.

The laser fixes an object's horizontal extent and its bottom (its footprint stands on the
floor, ``laser_height_m`` below the scan plane); the image has to say how tall it is. The
object is modelled as a prism standing on the floor over the cluster's points (vertical
sides, unknown height h, ``min`` … ``max_object_height_m``), and its top row is estimated
twice from the image, inside the columns the laser gives:

* **top edge** — for each candidate h (every ``height_step_m``), the cluster's points lifted to
  h project onto the object's top edge as the camera sees it (perspective and yaw included);
  the median vertical brightness gradient along that polyline scores h. The top is the
  *highest* h scoring at least ``edge_fraction`` of the best score: a printed face has strong
  edges inside it, the background above the object has few.
* **background contrast** — on each row between the highest allowed top and the scan line,
  the share of the object's columns whose colour differs by more than ``colour_threshold``
  from every sampled pixel of the same row just left and right of the object (the
  background beside it) is computed; a two-level step fitted to that profile puts the top
  where the rows turn from background-like (above) to object-like (below), provided the two
  levels differ by ``min_contrast``.

The two cues err in opposite directions (edges inside a texture pull the first one down,
a background much like the object pulls the second one down, clutter above the object pulls
the first one up), so the box's top is their mean (either alone when the other finds nothing;
the highest allowed top when neither does). The box's sides and bottom are the extent of the
cluster's points projected at every height from the floor to the height of that top (the
vertical edges of the object lean in the image when the camera is pitched). The box always
contains the projected cluster and lies inside the image.

Measured in ``docs/detection.md`` ("Refined boxes") with ``lcfusion eval``.
"""

from __future__ import annotations

import math
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lcfusion.core.geometry import project_points
from lcfusion.core.types import (
    BoxProposal,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    IntArray,
    UInt8Image,
)

__all__ = ["RefinementConfig", "refine_box"]

#: At most this many of a cluster's points (evenly spaced in scan order) trace the prism.
_MAX_POINTS = 40
#: A background strip narrower than this (cut by the image's side) is not used, pixels.
_MIN_FLANK_PX = 4
#: The contrast cue reads at most this many rows and columns of the object (evenly spaced).
_MAX_SAMPLES = 96


class RefinementConfig(BaseModel):
    """Settings of :func:`refine_box` (see the module docstring).

    Attributes:
        min_object_height_m: lowest object top, metres above the floor (above the scan plane).
        max_object_height_m: highest object top, metres above the floor.
        height_step_m: spacing of the candidate heights, metres.
        edge_fraction: a candidate top edge counts when its score reaches this share of the
            best one; the highest such candidate is the edge cue's top.
        colour_threshold: RGB distance (0–441) from every background sample above which an
            object pixel counts as unlike the background.
        min_contrast: smallest difference between the step's two levels (shares of pixels
            unlike the background) for the contrast cue to give a top.
        flank_frac: width of the background strips beside the object, as a share of its
            pixel width (at least 4 px).
        flank_samples: background pixels sampled per row and strip.
        stride_px: the contrast cue reads every ``stride_px``-th row (or fewer: at most 96
            rows and 96 columns).
        classify: what the pipeline classifies for a cluster with a refined box:
            ``"proposals"`` the default proposals (the refined box is only reported; their
            vote labels best), ``"refined"`` the refined crop alone, ``"both"`` the refined
            crop and the proposals, voted together.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_object_height_m: float = Field(default=0.35, gt=0.0)
    max_object_height_m: float = Field(default=2.0, gt=0.0)
    height_step_m: float = Field(default=0.02, gt=0.0)
    edge_fraction: float = Field(default=0.4, gt=0.0, le=1.0)
    colour_threshold: float = Field(default=20.0, gt=0.0)
    min_contrast: float = Field(default=0.25, ge=0.0, le=1.0)
    flank_frac: float = Field(default=0.3, gt=0.0)
    flank_samples: int = Field(default=4, ge=1)
    stride_px: int = Field(default=2, ge=1)
    classify: Literal["proposals", "refined", "both"] = "proposals"

    @model_validator(mode="after")
    def _ordered_heights(self) -> RefinementConfig:
        if self.max_object_height_m <= self.min_object_height_m:
            msg = (
                f"max_object_height_m ({self.max_object_height_m}) must exceed "
                f"min_object_height_m ({self.min_object_height_m})"
            )
            raise ValueError(msg)
        return self


def _row_minima(v: FloatArray) -> FloatArray:
    """Each row's smallest finite value, +inf for a row without one (no NaN warnings)."""
    minima: FloatArray = np.where(np.isfinite(v), v, np.inf).min(axis=1)
    return minima


def _finite_min(v: FloatArray) -> float:
    """The smallest finite value of ``v`` (NaN when it has none), without ``np.nanmin``'s
    copy and warning."""
    return float(np.fmin.reduce(v, axis=None))


def _finite_max(v: FloatArray) -> float:
    """The largest finite value of ``v`` (NaN when it has none)."""
    return float(np.fmax.reduce(v, axis=None))


def _even_indices(start: int, stop: int, count: int) -> IntArray:
    """``count`` integers evenly spaced from ``start`` to ``stop`` (inclusive, truncated):
    ``np.linspace(start, stop, count).astype(np.int64)``, without linspace where they are
    consecutive."""
    if count == stop - start + 1:
        return np.arange(start, stop + 1)
    indices: IntArray = np.linspace(start, stop, count).astype(np.int64)
    return indices


def _row_medians(v: FloatArray) -> FloatArray:
    """Each row's median of its finite values (every row has one): ``np.nanmedian(v, axis=1)``
    without its masked-array path, which cost a third of a refined box."""
    ordered = np.sort(v, axis=1)  # NaN last
    count = np.isfinite(v).sum(axis=1)
    rows = np.arange(v.shape[0])
    medians: FloatArray = 0.5 * (ordered[rows, (count - 1) // 2] + ordered[rows, count // 2])
    return medians


def _lifted_pixels(
    points_laser_m: FloatArray, heights_m: FloatArray, extrinsic: Extrinsic, camera: CameraModel
) -> tuple[FloatArray, FloatArray]:
    """(K, N) u and v of the points lifted to each height (laser-frame z = h), NaN if behind."""
    k, n = heights_m.size, points_laser_m.shape[0]
    lifted = np.repeat(points_laser_m[None, :, :], k, axis=0)
    lifted[:, :, 2] = heights_m[:, None]
    camera_points = extrinsic.laser_to_camera.apply(lifted.reshape(-1, 3))
    projection = project_points(camera_points, camera, extrinsic.convention)
    uv = np.where(projection.in_front[:, None], projection.uv_px, np.nan)
    return uv[:, 0].reshape(k, n), uv[:, 1].reshape(k, n)


def _edge_top(
    image: UInt8Image, u: FloatArray, v: FloatArray, config: RefinementConfig
) -> int | None:
    """The highest candidate whose lifted polyline lies on a strong horizontal edge, or None.

    Only the rectangle the polylines cover (one pixel of margin) is read.
    """
    # u and v are NaN together (a point behind the camera).
    v_min = _finite_min(v)
    if math.isnan(v_min):
        return None
    img_h, img_w = image.shape[:2]
    r0 = min(max(math.floor(v_min) - 2, 0), img_h - 1)
    r1 = min(max(math.ceil(_finite_max(v)) + 3, r0 + 1), img_h)
    if r1 - r0 < 3:
        return None  # every candidate's top edge above (or below) the image: no gradient
    c0 = min(max(math.floor(_finite_min(u)) - 1, 0), img_w - 1)
    c1 = min(max(math.ceil(_finite_max(u)) + 2, c0 + 1), img_w)
    gray = cv2.cvtColor(np.ascontiguousarray(image[r0:r1, c0:c1]), cv2.COLOR_RGB2GRAY)
    u = u - c0
    v = v - r0
    height, width = gray.shape
    difference = np.zeros(gray.shape, dtype=np.uint8)
    difference[1:-1] = cv2.absdiff(gray[2:], gray[:-2])
    # Slack up and down of half the rows between successive candidates (and one for the
    # rounding), so that an edge between two candidates' polylines is not missed.
    tops = _row_minima(v)
    steps = np.abs(np.diff(tops[np.isfinite(tops)]))
    slack = 1 + (math.ceil(float(steps.max()) / 2.0) if steps.size else 0)
    gradient = np.asarray(cv2.dilate(difference, np.ones((2 * slack + 1, 1), dtype=np.uint8)))
    rows = np.round(v)
    cols = np.round(u)
    inside = np.isfinite(rows) & (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    rows_i = np.where(inside, rows, 0).astype(np.int64)
    cols_i = np.where(inside, cols, 0).astype(np.int64)
    values = np.where(inside, gradient[rows_i, cols_i].astype(np.float64), np.nan)
    scores = np.full(values.shape[0], -1.0)
    usable = 2 * np.count_nonzero(inside, axis=1) >= inside.shape[1]
    if not np.any(usable):
        return None
    scores[usable] = _row_medians(values[usable])
    best = float(scores.max())
    if best <= 0.0:
        return None
    # Strong: near the best, and well above the typical candidate (noise on a plain wall).
    typical = float(_row_medians(scores[None, usable])[0])
    strong = np.flatnonzero(scores >= max(config.edge_fraction * best, 2.0 * typical))
    if strong.size == 0:
        return None
    candidate = int(strong.max())
    return math.floor(float(np.nanmin(v[candidate]))) + r0


def _contrast_top(
    image: UInt8Image, x0: int, x1: int, y_low: int, y_high: int, config: RefinementConfig
) -> int | None:
    """The row where the object's columns turn from background-like to object-like, or None.

    Rows ``y_low`` (the highest allowed top) to ``y_high`` (the scan line) are read.
    """
    width = image.shape[1]
    flank = max(_MIN_FLANK_PX, int(config.flank_frac * (x1 - x0)))
    # Rows every stride_px (more apart on tall spans), at most _MAX_SAMPLES columns.
    stride = max(config.stride_px, math.ceil((y_high + 1 - y_low) / _MAX_SAMPLES))
    rows = slice(y_low, y_high + 1, stride)
    # The sampled columns of the background strips left and right, then the object's; the
    # object's are distinct (at most one per column).
    strips = [(max(0, x0 - flank), x0), (x1, min(width, x1 + flank))]
    sampled = [
        first + _even_indices(0, last - first - 1, min(config.flank_samples, last - first))
        for first, last in strips
        if last - first >= _MIN_FLANK_PX
    ]
    if not sampled or x1 <= x0:
        return None
    n_background = sum(index.size for index in sampled)
    columns = np.concatenate([*sampled, _even_indices(x0, x1 - 1, min(_MAX_SAMPLES, x1 - x0))])
    pixels = image[rows][:, columns].astype(np.float32)
    background, span = pixels[:, :n_background], pixels[:, n_background:]
    if span.shape[0] < 2:
        return None
    # Per row, |a − b|² = |a|² + (|b|² − 2 a·b), the bracket minimised over the samples b
    # (one batched product, samples × columns): exact, for the colours are integers and
    # every term stays below 2²⁴.
    products = np.matmul(background, span.transpose(0, 2, 1))
    products *= -2.0
    products += np.einsum("rsk,rsk->rs", background, background)[:, :, None]
    nearest2 = products.min(axis=1) + np.einsum("rck,rck->rc", span, span)
    unlike = np.count_nonzero(nearest2 > config.colour_threshold**2, axis=1) / span.shape[1]
    n = unlike.size
    total = np.concatenate([[0.0], np.cumsum(unlike)])
    total2 = np.concatenate([[0.0], np.cumsum(unlike * unlike)])
    split = np.arange(1, n)
    above, below = split, n - split
    mean_above = total[split] / above
    mean_below = (total[n] - total[split]) / below
    cost = (total2[split] - above * mean_above**2) + (
        total2[n] - total2[split] - below * mean_below**2
    )
    cost = np.where(mean_below - mean_above >= config.min_contrast, cost, np.inf)
    if not np.any(np.isfinite(cost)):
        return None
    return y_low + int(split[int(np.argmin(cost))]) * stride


def refine_box(
    cluster: Cluster,
    image: UInt8Image,
    camera: CameraModel,
    extrinsic: Extrinsic,
    laser_height_m: float,
    config: RefinementConfig | None = None,
) -> BoxProposal | None:
    """The box of the object behind ``cluster``: laser sides and bottom, image top.

    ``image`` is the RGB frame (uint8, H×W×3) of ``camera``; ``laser_height_m`` the scan
    plane's height above the floor. Returns ``None`` when the cluster has no pixel in view or
    no point in front of the camera. The box (x1, y1 exclusive) lies in the image and holds
    every in-view pixel of the projected cluster.
    """
    config = config or RefinementConfig()
    if cluster.pixel_span_u is None:
        return None
    height, width = image.shape[:2]
    points = cluster.points_laser_m
    if points.shape[0] > _MAX_POINTS:
        points = points[np.linspace(0, points.shape[0] - 1, _MAX_POINTS).astype(np.int64)]
    start = config.min_object_height_m
    heights = np.arange(start, config.max_object_height_m + 1e-9, config.height_step_m)
    base = np.array([-laser_height_m, 0.0])  # the floor and the scan plane, laser-frame z
    u_all, v_all = _lifted_pixels(
        points, np.concatenate([base, heights - laser_height_m]), extrinsic, camera
    )
    if not np.any(np.isfinite(v_all)):
        return None
    floor_v, scan_v = v_all[0], v_all[1]
    # Only the points in the image's columns at the scan line trace the object's top: the
    # rest of a cluster reaching past the image's side has no pixels to score.
    in_columns = np.isfinite(u_all[1]) & (u_all[1] >= -0.5) & (u_all[1] < width - 0.5)
    if not np.any(in_columns):
        in_columns = np.isfinite(u_all[1])
    lifted_u, lifted_v = u_all[2:, in_columns], v_all[2:, in_columns]
    u_min, u_max = cluster.pixel_span_u
    x0 = min(max(math.floor(u_min + 0.5), 0), width - 1)
    x1 = min(max(math.ceil(u_max + 0.5), x0 + 1), width)
    seen = np.isfinite(scan_v)
    y_scan = math.floor(_finite_min(scan_v)) if np.any(seen) else None
    y_scan_low = math.ceil(_finite_max(scan_v)) if np.any(seen) else 0
    floor_max = _finite_max(floor_v)
    y_floor = float(height) if math.isnan(floor_max) else floor_max
    limit = _finite_min(lifted_v)
    y_limit = 0 if math.isnan(limit) else math.floor(limit)
    y_limit = min(max(y_limit, 0), height - 1)
    y_scan = height - 1 if y_scan is None else min(max(y_scan, 0), height - 1)

    tops = [
        top
        for top in (
            _edge_top(image, lifted_u, lifted_v, config),
            _contrast_top(image, x0, x1, y_limit, y_scan, config) if y_scan > y_limit else None,
        )
        if top is not None
    ]
    top = round(sum(tops) / len(tops)) if tops else y_limit
    top = min(max(top, y_limit), y_scan)

    # The prism up to the height whose top edge reaches the chosen row: its extent is the box.
    reached = np.flatnonzero(_row_minima(lifted_v) <= top)
    last = int(reached[0]) if reached.size else lifted_v.shape[0] - 1
    extent_u = np.concatenate([u_all[0], u_all[1], lifted_u[: last + 1].ravel()])
    extent_u = extent_u[np.isfinite(extent_u)]
    left = min(math.floor(float(extent_u.min()) + 0.5), x0) if extent_u.size else x0
    right = max(math.ceil(float(extent_u.max()) + 0.5), x1) if extent_u.size else x1
    bottom = max(math.ceil(y_floor + 0.5), y_scan_low + 1, y_scan + 1)
    box_x0 = min(max(left, 0), width - 1)
    box_x1 = min(max(right, box_x0 + 1), width)
    box_y0 = min(max(top, 0), height - 1)
    box_y1 = min(max(bottom, box_y0 + 1), height)
    return BoxProposal(box_x0, box_y0, box_x1, box_y1, cluster.label, 0)
