"""Artificial potential fields: attraction to the goal, repulsion from laser obstacles.

Everything here works in the **robot frame** (X forward, Y left, metres; the robot's
centre at the origin), so the controller never needs a map: the goal is expressed in the
robot frame from odometry, the obstacles come straight from the current scan.

Potentials and forces (forces are vectors, F = −∇U):

* attractive  U_a = ½·K_a·|q − q_g|²           →  F_a = −K_a·(q − q_g)
* repulsive   U_r = ½·K_r·(1/d − 1/ρ)²  (d < ρ) →  F_r = K_r·(1/d − 1/ρ)·(1/d²)·(q − o)/d

with d = |q − o| the distance to an obstacle point o (optionally minus the robot's radius)
and ρ the influence distance; U_r = 0 and F_r = 0 for d ≥ ρ. The thesis writes the
attractive force as a magnitude, F_a = K_a·|q − q_g|; here it is the vector, pointing at the
goal, whose magnitude is that same expression.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.geometry import scan_to_points
from lcfusion.core.types import FloatArray, LaserScan, Twist
from lcfusion.errors import NavigationError

__all__ = [
    "ObstacleModel",
    "PotentialConfig",
    "attractive_force",
    "attractive_potential",
    "beam_obstacles",
    "cluster_obstacles",
    "force_to_twist",
    "free_travel",
    "obstacle_points",
    "repulsive_force",
    "repulsive_potential",
    "scan_points_robot",
    "sector_obstacles",
    "select_heading",
]


class ObstacleModel(str, Enum):
    """How a scan becomes the set of repelling obstacle points.

    * ``sectors`` — the thesis: the laser's aperture is split into ``n_sectors`` equal
      sectors and the closest return of each sector is one obstacle.
    * ``clusters`` — consecutive beams are grouped where neighbouring returns are closer
      than ``cluster_jump_m``; the closest return of every group is one obstacle.
    * ``beams`` — every return within ρ is an obstacle, weighted by its beam's angular
      width in radians so the total force does not depend on the scanner's resolution.
    """

    SECTORS = "sectors"
    CLUSTERS = "clusters"
    BEAMS = "beams"


class PotentialConfig(BaseModel):
    """Gains of the potential field and of the force → velocity mapping.

    Attributes:
        k_attractive: K_a, 1/s² per metre (force units are m/s² for a unit mass).
        k_repulsive: K_r, m³/s² (per obstacle; per radian of aperture for ``beams``).
        influence_m: ρ, obstacles farther than this do not repel, metres.
        obstacle_model: see :class:`ObstacleModel`.
        n_sectors: sectors of the ``sectors`` model (the thesis uses 3).
        cluster_jump_m: gap between consecutive returns that starts a new cluster, metres.
        robot_radius_m: radius of the disc around the robot's footprint, metres (0.30: half
            the diagonal of a Pioneer 3-DX, 0.455 × 0.381 m).
        subtract_robot_radius: measure d from the footprint's edge (clearance) rather than
            from the robot's centre; the thesis uses the raw range.
        min_distance_m: d is clamped to at least this, so the repulsion stays finite, metres.
        attractive_cap: largest attractive force magnitude (a conic well beyond
            cap/K_a metres), or ``None`` for the pure quadratic well of the thesis.
        k_linear: v = k_linear·|F| before clipping, s.
        k_angular: ω = k_angular·(heading error to F), 1/s.
        max_linear_mps: clip of v, m/s.
        max_angular_radps: clip of |ω|, rad/s.
        heading_scaling: multiply v by max(0, cos(heading error)), so the robot turns before
            it drives when the force points sideways or backwards; the thesis does not.
        laser_offset_x_m: the laser's position ahead of the robot's centre, metres.
        gap_steering: point the attractive force along the free heading nearest the goal
            (:func:`select_heading`) instead of straight at the goal; not in the thesis.
        gap_lookahead_m: a heading is free when the disc can drive this far along it, m.
        gap_step_rad: spacing of the candidate headings, radians.
        gap_stickiness: weight of the change from the previous heading in the choice.
        gap_block_weight: cost, in radians of heading error, of a heading blocked at once.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    k_attractive: float = Field(default=0.5, gt=0.0)
    k_repulsive: float = Field(default=1.0, ge=0.0)
    influence_m: float = Field(default=1.5, gt=0.0)
    obstacle_model: ObstacleModel = ObstacleModel.SECTORS
    n_sectors: int = Field(default=3, ge=1)
    cluster_jump_m: float = Field(default=0.3, gt=0.0)
    robot_radius_m: float = Field(default=0.30, ge=0.0)
    subtract_robot_radius: bool = False
    min_distance_m: float = Field(default=0.02, gt=0.0)
    attractive_cap: float | None = Field(default=None, gt=0.0)
    k_linear: float = Field(default=0.5, gt=0.0)
    k_angular: float = Field(default=1.5, gt=0.0)
    max_linear_mps: float = Field(default=0.5, gt=0.0)
    max_angular_radps: float = Field(default=1.0, gt=0.0)
    heading_scaling: bool = False
    laser_offset_x_m: float = 0.0
    gap_steering: bool = False
    gap_lookahead_m: float = Field(default=2.0, gt=0.0)
    gap_step_rad: float = Field(default=math.radians(4.0), gt=0.0)
    gap_stickiness: float = Field(default=0.5, ge=0.0)
    gap_block_weight: float = Field(default=math.pi / 2.0, ge=0.0)


def attractive_potential(position_m: FloatArray, goal_m: FloatArray, k_attractive: float) -> float:
    """U_a = ½·K_a·|q − q_g|² at ``position_m`` (2,), metres, any common frame."""
    diff = np.asarray(position_m, dtype=np.float64) - np.asarray(goal_m, dtype=np.float64)
    return 0.5 * k_attractive * float(diff @ diff)


def attractive_force(
    position_m: FloatArray, goal_m: FloatArray, k_attractive: float, cap: float | None = None
) -> FloatArray:
    """F_a = −K_a·(q − q_g), (2,), pointing at the goal; magnitude clipped to ``cap``."""
    force = -k_attractive * (
        np.asarray(position_m, dtype=np.float64) - np.asarray(goal_m, dtype=np.float64)
    )
    if cap is not None:
        norm = float(np.hypot(force[0], force[1]))
        if norm > cap:
            force = force * (cap / norm)
    return force


def _distances(
    position_m: FloatArray, obstacles_m: FloatArray, radius_m: float, min_distance_m: float
) -> tuple[FloatArray, FloatArray]:
    away = np.asarray(position_m, dtype=np.float64)[None, :] - np.asarray(
        obstacles_m, dtype=np.float64
    ).reshape(-1, 2)
    centre = np.hypot(away[:, 0], away[:, 1])
    unit = away / np.maximum(centre, 1e-12)[:, None]
    return np.maximum(centre - radius_m, min_distance_m), unit


def repulsive_potential(
    position_m: FloatArray,
    obstacles_m: FloatArray,
    k_repulsive: float,
    influence_m: float,
    radius_m: float = 0.0,
    min_distance_m: float = 0.02,
    weights: FloatArray | None = None,
) -> float:
    """Σ ½·K_r·(1/d − 1/ρ)² over the obstacles (M, 2) with d < ρ; d = |q − o| − radius."""
    d, _ = _distances(position_m, obstacles_m, radius_m, min_distance_m)
    inside = d < influence_m
    terms = 0.5 * k_repulsive * (1.0 / d[inside] - 1.0 / influence_m) ** 2
    if weights is not None:
        terms = terms * np.asarray(weights, dtype=np.float64)[inside]
    return float(terms.sum())


def repulsive_force(
    position_m: FloatArray,
    obstacles_m: FloatArray,
    k_repulsive: float,
    influence_m: float,
    radius_m: float = 0.0,
    min_distance_m: float = 0.02,
    weights: FloatArray | None = None,
) -> FloatArray:
    """F_r = Σ K_r·(1/d − 1/ρ)·(1/d²)·û over obstacles with d < ρ; û points away from o.

    ``obstacles_m`` is (M, 2), metres, the same frame as ``position_m``; ``weights`` (M,)
    scales each obstacle's term. Returns a (2,) force; zero when nothing is within ρ.
    """
    d, unit = _distances(position_m, obstacles_m, radius_m, min_distance_m)
    inside = d < influence_m
    magnitude = k_repulsive * (1.0 / d - 1.0 / influence_m) / (d * d)
    magnitude = np.where(inside, magnitude, 0.0)
    if weights is not None:
        magnitude = magnitude * np.asarray(weights, dtype=np.float64)
    return np.asarray((magnitude[:, None] * unit).sum(axis=0), dtype=np.float64).reshape(2)


def scan_points_robot(
    scan: LaserScan, laser_offset_x_m: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The scan's valid returns in the robot frame: (points (N, 2), bearings (N,), index (N,)).

    Bearings are the laser-frame beam bearings (radians); the laser sits ``laser_offset_x_m``
    ahead of the robot's centre with its axes aligned to the robot's.
    """
    points = scan_to_points(scan)
    xy = np.array(points.xyz_m[:, :2], dtype=np.float64)
    xy[:, 0] += laser_offset_x_m
    return xy, np.asarray(points.bearings_rad), np.asarray(points.beam_index, dtype=np.float64)


def sector_obstacles(
    points_m: FloatArray,
    bearings_rad: FloatArray,
    aperture_rad: tuple[float, float],
    n_sectors: int,
) -> FloatArray:
    """The thesis' model: the closest return (by range from the robot's centre) per sector.

    ``aperture_rad`` is the scan's (first, last) beam bearing; it is split into ``n_sectors``
    equal sectors (for 180° and 3 sectors: right, front, left). Returns (≤ n_sectors, 2).
    """
    low, high = min(aperture_rad), max(aperture_rad)
    if points_m.shape[0] == 0:
        return np.zeros((0, 2))
    width = max(high - low, 1e-12) / n_sectors
    sector = np.clip(((bearings_rad - low) // width).astype(np.int64), 0, n_sectors - 1)
    distance = np.hypot(points_m[:, 0], points_m[:, 1])
    chosen = []
    for k in range(n_sectors):
        members = np.flatnonzero(sector == k)
        if members.size:
            chosen.append(members[np.argmin(distance[members])])
    return np.asarray(points_m[np.asarray(chosen, dtype=np.int64)], dtype=np.float64)


def cluster_obstacles(points_m: FloatArray, beam_index: FloatArray, jump_m: float) -> FloatArray:
    """The closest return of each run of consecutive beams whose neighbours are < ``jump_m``.

    ``points_m`` (N, 2) in beam order with their ``beam_index`` (N,); a skipped (invalid)
    beam also ends a run. Returns (clusters, 2).
    """
    if points_m.shape[0] == 0:
        return np.zeros((0, 2))
    step = np.hypot(*np.diff(points_m, axis=0).T)
    breaks = (step > jump_m) | (np.diff(beam_index) > 1)
    labels = np.concatenate([[0], np.cumsum(breaks)])
    distance = np.hypot(points_m[:, 0], points_m[:, 1])
    order = np.lexsort((distance, labels))
    first = np.concatenate([[True], labels[order][1:] != labels[order][:-1]])
    return np.asarray(points_m[order[first]], dtype=np.float64)


def beam_obstacles(
    points_m: FloatArray, angle_increment_rad: float, influence_m: float, radius_m: float
) -> tuple[FloatArray, FloatArray]:
    """Every return closer than ρ (+ radius) with its weight |angle increment| (radians)."""
    near = np.hypot(points_m[:, 0], points_m[:, 1]) < influence_m + radius_m
    kept = np.asarray(points_m[near], dtype=np.float64)
    return kept, np.full(kept.shape[0], abs(angle_increment_rad))


def obstacle_points(
    scan: LaserScan, config: PotentialConfig
) -> tuple[FloatArray, FloatArray | None]:
    """The repelling obstacle points (M, 2) in the robot frame and their weights, per model."""
    points, bearings, index = scan_points_robot(scan, config.laser_offset_x_m)
    model = ObstacleModel(config.obstacle_model)
    if model is ObstacleModel.SECTORS:
        aperture = (scan.angle_min_rad, scan.angle_max_rad)
        return sector_obstacles(points, bearings, aperture, config.n_sectors), None
    if model is ObstacleModel.CLUSTERS:
        return cluster_obstacles(points, index, config.cluster_jump_m), None
    radius = config.robot_radius_m if config.subtract_robot_radius else 0.0
    return beam_obstacles(points, scan.angle_increment_rad, config.influence_m, radius)


def force_to_twist(force: FloatArray, config: PotentialConfig) -> Twist:
    """The velocity command for a robot-frame force (2,): drive along it, turn towards it.

    v = min(k_linear·|F|, v_max) (times max(0, cos α) with ``heading_scaling``) and
    ω = clip(k_angular·α, ±ω_max), where α = atan2(F_y, F_x) is the heading error.
    """
    fx, fy = float(force[0]), float(force[1])
    if not (math.isfinite(fx) and math.isfinite(fy)):
        raise NavigationError(f"force must be finite, got ({fx}, {fy})")
    magnitude = math.hypot(fx, fy)
    if magnitude == 0.0:
        return Twist(0.0, 0.0)
    alpha = math.atan2(fy, fx)
    v = min(config.k_linear * magnitude, config.max_linear_mps)
    if config.heading_scaling:
        v *= max(0.0, math.cos(alpha))
    w = max(-config.max_angular_radps, min(config.max_angular_radps, config.k_angular * alpha))
    return Twist(v, w)


def free_travel(points_m: FloatArray, headings_rad: FloatArray, radius_m: float) -> FloatArray:
    """(H,) how far the disc of ``radius_m`` drives along each heading before touching a point.

    Robot frame, metres; a point (M, 2) blocks heading h when its lateral offset from the
    line along h is below the radius; the travel is then s − √(r² − lateral²) with s the
    point's distance along h. ``inf`` where nothing blocks, 0 where the disc already touches.
    """
    h = np.stack([np.cos(headings_rad), np.sin(headings_rad)], axis=1)
    if points_m.shape[0] == 0:
        return np.full(h.shape[0], np.inf)
    along = h @ points_m.T
    lateral2 = (points_m * points_m).sum(axis=1)[None, :] - along * along
    blocked = (lateral2 < radius_m * radius_m) & (along > -radius_m)
    travel = along - np.sqrt(np.maximum(radius_m * radius_m - lateral2, 0.0))
    travel = np.where(blocked, np.maximum(travel, 0.0), np.inf)
    return np.asarray(travel.min(axis=1), dtype=np.float64)


def select_heading(
    points_m: FloatArray,
    goal_bearing_rad: float,
    radius_m: float,
    lookahead_m: float,
    aperture_rad: tuple[float, float],
    step_rad: float,
    previous_rad: float | None = None,
    stickiness: float = 0.5,
    block_weight: float = math.pi / 2.0,
    min_travel_m: float = 0.2,
) -> float:
    """The robot-frame heading to drive along: the free one closest to the goal's bearing.

    Candidates span ``aperture_rad`` (the laser's, where obstacles are known) every
    ``step_rad``, with s = :func:`free_travel` metres of free driving each. The chosen one
    minimises

        |h − goal bearing| + stickiness·|h − previous| + block_weight·max(0, 1 − s/L)

    over the candidates with s ≥ ``min_travel_m`` (the second term stops flipping between
    two equally good gaps, the third prefers open headings). When none has ``min_travel_m``
    the most open candidate is returned. Radians.
    """
    low, high = min(aperture_rad), max(aperture_rad)
    n = max(int((high - low) / step_rad) + 1, 1)
    headings = np.asarray(np.linspace(low, high, n), dtype=np.float64)
    if low <= goal_bearing_rad <= high:
        headings = np.append(headings, goal_bearing_rad)
    near = np.hypot(points_m[:, 0], points_m[:, 1]) < lookahead_m + radius_m
    travel = free_travel(points_m[near], headings, radius_m)
    cost = np.abs(np.angle(np.exp(1j * (headings - goal_bearing_rad))))
    if previous_rad is not None:
        cost = cost + stickiness * np.abs(np.angle(np.exp(1j * (headings - previous_rad))))
    # a heading blocked after s metres costs as much as turning (1 − s/L)·block_weight away
    cost = cost + block_weight * np.clip(1.0 - travel / lookahead_m, 0.0, 1.0)
    cost = np.where(travel >= min_travel_m, cost, np.inf)
    if not np.isfinite(cost).any():
        return float(headings[int(np.argmax(travel))])
    return float(headings[int(np.argmin(cost))])
