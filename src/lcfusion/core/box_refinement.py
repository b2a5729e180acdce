"""Box refinement: one box that fits the object, from the laser's geometry and the image.

The laser fixes an object's horizontal extent and its bottom (its footprint stands on the
floor, ``laser_height_m`` below the scan plane); the image has to say how tall it is. The
object is modelled as a prism standing on the floor over the cluster's points (vertical
sides, unknown height h, ``min`` … ``max_object_height_m``), and its top row is estimated
twice from the image, inside the columns the laser gives:

* **top edge** — for each candidate h (every ``height_step_m``), the cluster's points lifted to
  h project onto the object's top edge as the camera sees it (perspective and yaw included);
  the median vertical brightness gradient along that polyline scores h. A candidate whose
  edge also runs on behind the object (in background strips on both sides, past a gap of
  ``line_gap_frac`` of its width: a wall's edge under the ceiling, a shelf, a window frame)
  scores 0. The top is the *highest* h scoring at least ``edge_fraction`` of the best score
  (a printed face has strong edges inside it, the background above the object has few), at
  the row within the candidates' spacing where the undilated gradient is strongest.
* **background contrast** — on each row between the highest allowed top and the scan line,
  the share of the object's columns whose colour differs by more than ``colour_threshold``
  from every sampled pixel of the same row just left and right of the object (the
  background beside it) is computed; a two-level step fitted to that profile puts the top
  where the rows turn from background-like (above) to object-like (below), provided the two
  levels differ by ``min_contrast``. Where no step is found but the rows are object-like
  from the image's top edge down (and the highest allowed top lies above the image), the
  object is taller than the view and the box reaches the image's top.

The two cues err in opposite directions (edges inside a texture or a background line the
strips miss pull the first one off, a background much like the object pulls the second one
down, clutter above the object pulls either up), so the box's top is their mean (either alone
when the other finds nothing; the highest allowed top when neither does). The box's sides
and bottom are the extent of the cluster's points projected at every height from the floor
to the height of that top (the vertical edges of the object lean in the image when the
camera is pitched). The box always contains the projected cluster and lies inside the image.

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
    BoolArray,
    BoxProposal,
    CameraModel,
    Cluster,
    Extrinsic,
    FloatArray,
    IntArray,
    UInt8Image,
)

__all__ = ["RefinementConfig", "refine_box"]

#: At most this many of a cluster's points (evenly spaced in scan order) trace the candidate
#: tops (all of them give the box's bottom and sides).
_MAX_POINTS = 24
#: A background strip narrower than this (cut by the image's side) is not used, pixels.
_MIN_FLANK_PX = 4
#: The contrast cue reads at most this many rows and columns of the object (evenly spaced).
_MAX_SAMPLES = 96
#: A line behind the object counts against a candidate top edge from this many candidates
#: away (up and down), for it may slope otherwise than the object's top edge in the image.
_LINE_REACH = 2
#: A row of the contrast cue is object-like when at least this share of the object's
#: columns is unlike the background, background-like below the second share.
_OBJECT_LIKE = 0.5
_BACKGROUND_LIKE = 0.25
#: The contrast cue's rows read at the image's top edge to tell an object reaching above it.
_TOP_ROWS = 3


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
        line_gap_frac: the edge cue's background strips (``flank_frac`` of the object's
            pixel width) begin this share of the width beyond the cluster's projected sides,
            past the part of the object a short or offset cluster leaves out.
        line_ratio: a candidate top edge is a line behind the object, not its top, when the
            background strips on both sides show at least this share of its gradient.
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
    line_gap_frac: float = Field(default=0.15, ge=0.0)
    line_ratio: float = Field(default=0.5, gt=0.0)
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
    """``count`` integers evenly spaced from ``start`` to ``stop`` (both included when
    ``count`` > 1; the exact floor of each fractional position)."""
    if count <= 1:
        return np.full(count, start)
    indices: IntArray = start + (np.arange(count) * (stop - start)) // (count - 1)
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
    points_laser_m: FloatArray,
    heights_m: FloatArray,
    outline_m: FloatArray,
    extrinsic: Extrinsic,
    camera: CameraModel,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """u and v (pixels, NaN if behind the camera) of ``points_laser_m`` lifted to each height
    (laser-frame z = h; (K, N) each), then of ``outline_m``'s points as they are ((M,) each),
    in one projection."""
    k, n = heights_m.size, points_laser_m.shape[0]
    lifted = np.repeat(points_laser_m[None, :, :], k, axis=0)
    lifted[:, :, 2] = heights_m[:, None]
    every = np.concatenate([lifted.reshape(-1, 3), outline_m])
    projection = project_points(
        extrinsic.laser_to_camera.apply(every), camera, extrinsic.convention
    )
    u, v = projection.uv_px[:, 0], projection.uv_px[:, 1]  # NaN where not in front
    return u[: k * n].reshape(k, n), v[: k * n].reshape(k, n), u[k * n :], v[k * n :]


def _gather(image: UInt8Image, rows: FloatArray, cols: FloatArray) -> tuple[FloatArray, BoolArray]:
    """``image[rows, cols]`` as floats (NaN where a position is not finite or outside the
    image) and the mask of the positions inside."""
    height, width = image.shape[:2]
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)  # False where NaN
    rows_i = np.where(inside, rows, 0).astype(np.int64)
    cols_i = np.where(inside, cols, 0).astype(np.int64)
    values: FloatArray = np.where(inside, image[rows_i, cols_i].astype(np.float64), np.nan)
    return values, inside


def _background_lines(
    gradient: UInt8Image,
    rows: FloatArray,
    cols: FloatArray,
    strips: list[tuple[int, int]],
) -> FloatArray:
    """Per candidate, how strongly its edge runs on behind the object: the median gradient
    along the candidate's end rows in each background strip, the weaker of the two strips
    (a line seen on one side only may be a neighbour's top), then the strongest over the
    candidates within :data:`_LINE_REACH` (the line may slope otherwise than the object's
    top edge). 0 where no strip is wide enough."""
    height = gradient.shape[0]
    k = rows.shape[0]
    ends = (  # NaN (behind the camera) is never an end
        np.argmin(np.fmin(cols, np.inf), axis=1),
        np.argmax(np.fmax(cols, -np.inf), axis=1),
    )
    sides = []
    for end, (first, last) in zip(ends, strips, strict=True):
        if last - first < _MIN_FLANK_PX:
            continue
        row = rows[np.arange(k), end]
        valid = (row >= 0) & (row < height)  # False where NaN
        medians = _row_medians(
            gradient[np.where(valid, row, 0).astype(np.int64), first:last].astype(np.float64)
        )
        sides.append(np.where(valid, medians, 0.0))
    if not sides:
        return np.zeros(k)
    line: FloatArray = np.minimum.reduce(sides)
    reach = line.copy()
    for shift in range(1, _LINE_REACH + 1):
        np.maximum(reach[shift:], line[:-shift], out=reach[shift:])
        np.maximum(reach[:-shift], line[shift:], out=reach[:-shift])
    return reach


def _edge_top(
    image: UInt8Image,
    u: FloatArray,
    v: FloatArray,
    candidate_tops: FloatArray,
    config: RefinementConfig,
) -> int | None:
    """The highest candidate whose lifted polyline lies on a strong horizontal edge of the
    object's own (not a line running on behind it), at the row that edge lies on; or None.

    ``candidate_tops`` is each polyline's highest row (``_row_minima(v)``). Only the
    rectangle the polylines and the background strips beside them cover is read.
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
    u_lo, u_hi = _finite_min(u), _finite_max(u)
    span = u_hi - u_lo
    strip = max(_MIN_FLANK_PX, int(config.flank_frac * span))
    gap = int(config.line_gap_frac * span)
    c0 = min(max(math.floor(u_lo) - 1 - gap - strip, 0), img_w - 1)
    c1 = min(max(math.ceil(u_hi) + 2 + gap + strip, c0 + 1), img_w)
    gray = cv2.cvtColor(np.ascontiguousarray(image[r0:r1, c0:c1]), cv2.COLOR_RGB2GRAY)
    u = u - c0
    v = v - r0
    width = gray.shape[1]
    difference = np.zeros(gray.shape, dtype=np.uint8)
    difference[1:-1] = cv2.absdiff(gray[2:], gray[:-2])
    # Slack up and down of half the rows between successive candidates (and one for the
    # rounding), so that an edge between two candidates' polylines is not missed.
    tops = candidate_tops[np.isfinite(candidate_tops)]
    steps = np.abs(tops[1:] - tops[:-1])
    slack = 1 + (math.ceil(float(steps.max()) / 2.0) if steps.size else 0)
    gradient: UInt8Image = np.asarray(
        cv2.dilate(difference, np.ones((2 * slack + 1, 1), dtype=np.uint8)), dtype=np.uint8
    )
    rows = np.round(v)
    cols = np.round(u)
    values, inside = _gather(gradient, rows, cols)
    scores = np.full(values.shape[0], -1.0)
    usable = 2 * np.count_nonzero(inside, axis=1) >= inside.shape[1]
    if not np.any(usable):
        return None
    scores[usable] = _row_medians(values[usable])
    left, right = math.floor(u_lo) - c0, math.ceil(u_hi) + 1 - c0
    strips = [
        (max(0, left - gap - strip), max(0, left - gap)),
        (min(width, right + gap), min(width, right + gap + strip)),
    ]
    behind = _background_lines(gradient, rows, cols, strips)
    # A line running on behind the object (a wall's edge under the ceiling, a shelf) is not
    # its top: such candidates score 0.
    scores[(behind >= config.line_ratio * scores) & usable] = 0.0
    best = float(scores.max())
    if best <= 0.0:
        return None
    # Strong: near the best, and well above the typical candidate (noise on a plain wall).
    typical = float(_row_medians(scores[None, usable])[0])
    strong = np.flatnonzero(scores >= max(config.edge_fraction * best, 2.0 * typical))
    if strong.size == 0:
        return None
    candidate = int(strong.max())
    # The row the edge lies on: the polyline shifted by the offset (within the slack) whose
    # undilated gradient is strongest; the dilation alone would put the top up to the slack
    # too high.
    offsets = np.arange(-slack, slack + 1)
    shifted, _ = _gather(
        difference, rows[candidate][None, :] + offsets[:, None], cols[candidate][None, :]
    )
    placed = np.isfinite(shifted).any(axis=1)
    along = np.full(offsets.size, -1.0)
    along[placed] = _row_medians(shifted[placed])
    offset = int(offsets[int(np.argmax(along))])
    return math.floor(float(candidate_tops[candidate])) + offset


def _contrast_top(
    image: UInt8Image, x0: int, x1: int, y_low: int, y_high: int, config: RefinementConfig
) -> tuple[int | None, bool]:
    """The row where the object's columns turn from background-like to object-like (or
    None), and whether the object fills its columns from the image's top edge down.

    Rows ``y_low`` (the highest allowed top) to ``y_high`` (the scan line) are read. The
    object fills them when ``y_low`` is the image's top row, the first rows are object-like
    and hardly any row is background-like: an object taller than the view.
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
        return None, False
    n_background = sum(index.size for index in sampled)
    columns = np.concatenate([*sampled, _even_indices(x0, x1 - 1, min(_MAX_SAMPLES, x1 - x0))])
    pixels = image[rows][:, columns].astype(np.float32)
    background, span = pixels[:, :n_background], pixels[:, n_background:]
    if span.shape[0] < 2:
        return None, False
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
    if np.any(np.isfinite(cost)):
        return y_low + int(split[int(np.argmin(cost))]) * stride, False
    fills = bool(
        y_low == 0
        and float(unlike[:_TOP_ROWS].sum()) >= _OBJECT_LIKE * min(_TOP_ROWS, unlike.size)
        and np.quantile(unlike, 0.1) >= _BACKGROUND_LIKE
    )
    return None, fills


def _top_row(
    image: UInt8Image,
    u: FloatArray,
    v: FloatArray,
    candidate_tops: FloatArray,
    columns: tuple[int, int],
    span: tuple[int, int],
    config: RefinementConfig,
) -> int:
    """The box's top row from the two cues (see the module docstring), within ``span``: the
    highest allowed top and the scan line. ``columns`` are the object's (x0, x1 exclusive);
    ``u``, ``v`` and ``candidate_tops`` the traced points at each candidate height."""
    y_limit, y_scan = span
    contrast, fills = (
        _contrast_top(image, *columns, y_limit, y_scan, config)
        if y_scan > y_limit
        else (None, False)
    )
    if fills:
        return y_limit  # taller than the view: the edge cue could only find texture
    edge = _edge_top(image, u, v, candidate_tops, config)
    tops = [t for t in (edge, contrast) if t is not None]
    top = round(sum(tops) / len(tops)) if tops else y_limit
    return min(max(top, y_limit), y_scan)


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
    if config is None:
        config = RefinementConfig()
    if cluster.pixel_span_u is None:
        return None
    height, width = image.shape[:2]
    every = cluster.points_laser_m
    traced = every
    if every.shape[0] > _MAX_POINTS:
        traced = every[_even_indices(0, every.shape[0] - 1, _MAX_POINTS)]
    start = config.min_object_height_m
    heights = np.arange(start, config.max_object_height_m + 1e-9, config.height_step_m)
    # Every point of the cluster on the floor and in the scan plane (laser-frame z), for the
    # box's bottom and sides; the traced points at the scan plane and each candidate height.
    outline = np.concatenate([every, every])
    n_every = every.shape[0]
    outline[:n_every, 2] = -laser_height_m
    outline[n_every:, 2] = 0.0
    u_all, v_all, outline_u, outline_v = _lifted_pixels(
        traced, np.concatenate([[0.0], heights - laser_height_m]), outline, extrinsic, camera
    )
    if math.isnan(_finite_max(u_all[0])):
        return None  # no traced point in front of the camera
    floor_u, scan_u = outline_u[:n_every], outline_u[n_every:]
    floor_v, scan_v = outline_v[:n_every], outline_v[n_every:]
    # Only the points in the image's columns at the scan line trace the object's top: the
    # rest of a cluster reaching past the image's side has no pixels to score.
    in_columns = (u_all[0] >= -0.5) & (u_all[0] < width - 0.5)  # False where NaN
    if not np.any(in_columns):
        in_columns = np.isfinite(u_all[0])
    lifted_u, lifted_v = u_all[1:, in_columns], v_all[1:, in_columns]
    u_min, u_max = cluster.pixel_span_u
    x0 = min(max(math.floor(u_min + 0.5), 0), width - 1)
    x1 = min(max(math.ceil(u_max + 0.5), x0 + 1), width)
    scan_top, scan_low = _finite_min(scan_v), _finite_max(scan_v)
    y_scan = None if math.isnan(scan_top) else math.floor(scan_top)
    y_scan_low = 0 if math.isnan(scan_low) else math.ceil(scan_low)
    floor_max = _finite_max(floor_v)
    y_floor = float(height) if math.isnan(floor_max) else floor_max
    limit = _finite_min(lifted_v)
    y_limit = 0 if math.isnan(limit) else math.floor(limit)
    y_limit = min(max(y_limit, 0), height - 1)
    y_scan = height - 1 if y_scan is None else min(max(y_scan, 0), height - 1)

    candidate_tops = _row_minima(lifted_v)
    top = _top_row(image, lifted_u, lifted_v, candidate_tops, (x0, x1), (y_limit, y_scan), config)

    # The prism up to the height whose top edge reaches the chosen row: its extent is the box.
    reached = np.flatnonzero(candidate_tops <= top)
    last = int(reached[0]) if reached.size else lifted_v.shape[0] - 1
    extent_u = np.concatenate([floor_u, scan_u, lifted_u[: last + 1].ravel()])
    extent_u = extent_u[np.isfinite(extent_u)]
    left = min(math.floor(float(extent_u.min()) + 0.5), x0) if extent_u.size else x0
    right = max(math.ceil(float(extent_u.max()) + 0.5), x1) if extent_u.size else x1
    bottom = max(math.ceil(y_floor + 0.5), y_scan_low + 1, y_scan + 1)
    box_x0 = min(max(left, 0), width - 1)
    box_x1 = min(max(right, box_x0 + 1), width)
    box_y0 = min(max(top, 0), height - 1)
    box_y1 = min(max(bottom, box_y0 + 1), height)
    return BoxProposal(box_x0, box_y0, box_x1, box_y1, cluster.label, 0)
