"""Tracks of laser objects: ids that persist across frames, velocities, and a vote per track.

:class:`MultiObjectTracker` follows objects through a stream of frames. Each frame hands it
the objects' positions (cluster centroids) and, where the classifier saw them, their class
scores; it answers with every live :class:`Track`.

* **Filter.** One constant-velocity Kalman filter per track, state ``[x, y, vx, vy]`` (m,
  m/s) in the frame of the measurements: the odometry/world frame when the source knows the
  robot's pose, else the laser frame (then a moving robot moves every track; say which in
  :attr:`Track.frame`). Process noise is white acceleration of standard deviation
  ``accel_std_mps2`` (the discrete model of Bar-Shalom, *Estimation with Applications to
  Tracking and Navigation*, §6.3.2), measurement noise ``position_std_m`` in x and y.
* **Association.** Predicted positions against measured ones: Euclidean distance, a pair
  farther than ``gate_m`` never matched, the rest assigned one-to-one at least total
  distance (Hungarian, :func:`lcfusion.core.assignment.match_within`).
* **Life.** An unmatched measurement starts a tentative track; ``birth_hits`` consecutive
  matches confirm it and give it the next id (ids are never reused); a tentative track dies
  at its first miss, a confirmed one after more than ``death_misses`` consecutive misses
  (coasting on its prediction meanwhile, as through an occlusion).
* **Vote.** A track sums the class scores of its observations with exponential forgetting
  (``forgetting`` per scored observation: the cumulative vote of the thesis, carried over
  the track's life). Its label changes only when another label's sum exceeds the current
  one's by the factor ``hysteresis``; its confidence is the label's share of the sum.

Pure: numpy and scipy, no I/O; :class:`~lcfusion.core.ports.Tracker` is its port.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lcfusion.core.types import FloatArray
from lcfusion.errors import TrackingError

__all__ = [
    "ConstantVelocityFilter",
    "Measurement",
    "MultiObjectTracker",
    "Track",
    "TrackVote",
    "TrackerConfig",
]


class TrackerConfig(BaseModel):
    """Settings of :class:`MultiObjectTracker` (see the module docstring).

    Attributes:
        gate_m: largest distance between a track's predicted and a measured position that
            may be matched, metres.
        birth_hits: consecutive matches that confirm a track (≥ 1).
        death_misses: consecutive misses a confirmed track survives (≥ 0).
        accel_std_mps2: white-acceleration process noise, m/s².
        position_std_m: measurement noise of a position, metres.
        initial_speed_std_mps: uncertainty of a new track's velocity (born at rest), m/s.
        forgetting: factor applied to a track's vote before each scored observation, in
            (0, 1] (1: no forgetting).
        hysteresis: how many times another label's vote must exceed the current label's
            before the label changes, ≥ 1.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    gate_m: float = Field(default=0.5, gt=0.0)
    birth_hits: int = Field(default=2, ge=1)
    death_misses: int = Field(default=5, ge=0)
    accel_std_mps2: float = Field(default=1.0, ge=0.0)
    position_std_m: float = Field(default=0.05, gt=0.0)
    initial_speed_std_mps: float = Field(default=1.0, gt=0.0)
    forgetting: float = Field(default=0.9, gt=0.0, le=1.0)
    hysteresis: float = Field(default=1.0, ge=1.0)


@dataclass(frozen=True)
class Measurement:
    """One object seen in a frame.

    Attributes:
        x_m / y_m: its position (a cluster centroid) in the tracking frame, metres.
        scores: the classifier's class scores for it (top-5 probabilities), or empty when it
            was not classified this frame.
    """

    x_m: float
    y_m: float
    scores: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Track:
    """A tracked object after a frame.

    Attributes:
        id: its id (confirmed tracks only; ``None`` while tentative). Never reused.
        position_m: filtered position ``(x, y)``, metres, in ``frame``.
        velocity_mps: filtered velocity ``(vx, vy)``, m/s, in ``frame``.
        frame: the frame of the measurements (``odom``, ``map``, the laser's frame …).
        age: frames since the track was born (0 in its first frame).
        hits: frames in which it was matched.
        misses: consecutive frames without a match (0 when matched now).
        measurement: index of the measurement matched this frame, or ``None``.
        label: the voted label, or ``None`` before any scored observation.
        label_confidence: the label's share of the track's vote, in [0, 1].
    """

    id: int | None
    position_m: tuple[float, float]
    velocity_mps: tuple[float, float]
    frame: str
    age: int
    hits: int
    misses: int
    measurement: int | None
    label: str | None
    label_confidence: float

    @property
    def confirmed(self) -> bool:
        """Whether the track has an id (it was matched ``birth_hits`` times in a row)."""
        return self.id is not None


class ConstantVelocityFilter:
    """A Kalman filter of state ``[x, y, vx, vy]`` (m, m/s) with white-acceleration noise.

    With this model and a measurement of x and y with independent noise, the x and y axes
    never correlate (F, Q, H and R are block-diagonal, and so is the first covariance), so
    the filter runs as two filters of ``[position, velocity]``, in scalar arithmetic: the
    same numbers as the 4×4 matrix form (tested), at a fraction of its cost per track.

    Args:
        x_m / y_m: the first measured position, metres.
        config: the noise settings.
        vx_mps / vy_mps: the first velocity, m/s (a new track starts at rest).
    """

    def __init__(
        self,
        x_m: float,
        y_m: float,
        config: TrackerConfig,
        vx_mps: float = 0.0,
        vy_mps: float = 0.0,
    ) -> None:
        p = config.position_std_m**2
        v = config.initial_speed_std_mps**2
        # Per axis: position, velocity, and the covariance entries pp, pv, vv.
        self._axes = [
            [float(x_m), float(vx_mps), p, 0.0, v],
            [float(y_m), float(vy_mps), p, 0.0, v],
        ]
        self._accel2 = config.accel_std_mps2**2
        self._r = config.position_std_m**2

    @property
    def position(self) -> tuple[float, float]:
        """``(x, y)``, metres."""
        return self._axes[0][0], self._axes[1][0]

    @property
    def velocity(self) -> tuple[float, float]:
        """``(vx, vy)``, m/s."""
        return self._axes[0][1], self._axes[1][1]

    @property
    def state(self) -> FloatArray:
        """``[x, y, vx, vy]`` as an array."""
        (x, vx, *_), (y, vy, *_) = self._axes
        return np.array([x, y, vx, vy])

    @property
    def covariance(self) -> FloatArray:
        """The 4×4 covariance of :attr:`state`."""
        out = np.zeros((4, 4))
        for axis, (_, _, pp, pv, vv) in enumerate(self._axes):
            out[axis, axis] = pp
            out[axis, axis + 2] = out[axis + 2, axis] = pv
            out[axis + 2, axis + 2] = vv
        return out

    def predict(self, dt_s: float) -> None:
        """Move the state ``dt_s`` seconds ahead: x += v·dt, P = F P Fᵀ + Q."""
        q = self._accel2
        dt2 = dt_s * dt_s
        qpp, qpv, qvv = q * dt2 * dt2 / 4.0, q * dt2 * dt_s / 2.0, q * dt2
        for axis in self._axes:
            pos, vel, pp, pv, vv = axis
            axis[0] = pos + vel * dt_s
            axis[2] = pp + 2.0 * dt_s * pv + dt2 * vv + qpp
            axis[3] = pv + dt_s * vv + qpv
            axis[4] = vv + qvv

    def update(self, x_m: float, y_m: float) -> None:
        """Fuse a measured position (H = [I 0], R = σ²I), in Joseph form."""
        r = self._r
        for axis, z in zip(self._axes, (x_m, y_m), strict=True):
            pos, vel, pp, pv, vv = axis
            s = pp + r
            k0, k1 = pp / s, pv / s
            innovation = z - pos
            axis[0] = pos + k0 * innovation
            axis[1] = vel + k1 * innovation
            # Joseph form (I − KH) P (I − KH)ᵀ + K R Kᵀ, per axis.
            a = 1.0 - k0
            axis[2] = a * a * pp + k0 * k0 * r
            axis[3] = a * (pv - k1 * pp) + k0 * k1 * r
            axis[4] = vv - 2.0 * k1 * pv + k1 * k1 * pp + k1 * k1 * r


class TrackVote:
    """A track's cumulative class vote with forgetting and label hysteresis.

    Args:
        forgetting: factor on the sums before each scored observation, in (0, 1].
        hysteresis: factor by which a challenger must lead before the label changes, ≥ 1.
    """

    def __init__(self, forgetting: float, hysteresis: float) -> None:
        self._forgetting = forgetting
        self._hysteresis = hysteresis
        self.sums: dict[str, float] = {}
        self.label: str | None = None

    def add(self, scores: Mapping[str, float]) -> None:
        """Add one observation's class scores (nothing happens for empty scores)."""
        if not scores:
            return
        for key in self.sums:
            self.sums[key] *= self._forgetting
        for label, score in scores.items():
            self.sums[label] = self.sums.get(label, 0.0) + float(score)
        best = max(self.sums, key=lambda key: (self.sums[key], key))
        if self.label is None or self.sums[best] > self._hysteresis * self.sums[self.label]:
            self.label = best

    @property
    def confidence(self) -> float:
        """The label's share of the vote, in [0, 1] (0 before any observation)."""
        total = sum(self.sums.values())
        if self.label is None or total <= 0.0:
            return 0.0
        return self.sums[self.label] / total


@dataclass
class _State:
    filter: ConstantVelocityFilter
    vote: TrackVote
    id: int | None = None
    age: int = 0
    hits: int = 1
    streak: int = 1
    misses: int = 0
    measurement: int | None = None


class MultiObjectTracker:
    """Tracks of measured positions (see the module docstring); the
    :class:`~lcfusion.core.ports.Tracker` port's implementation.

    Args:
        config: the settings (default :class:`TrackerConfig`).
        frame: the name of the measurements' frame, reported in each :class:`Track`.
    """

    def __init__(self, config: TrackerConfig | None = None, frame: str = "laser") -> None:
        self.config = config if config is not None else TrackerConfig()
        self.frame = frame
        self._tracks: list[_State] = []
        self._next_id = 0
        self._stamp_s: float | None = None

    def update(self, stamp_s: float, measurements: Sequence[Measurement]) -> list[Track]:
        """Advance every track to ``stamp_s`` (seconds), match ``measurements`` and return
        the live tracks, confirmed ones first by id, then tentative ones by birth.

        Raises:
            TrackingError: ``stamp_s`` is not finite or earlier than the previous frame's.
        """
        if not math.isfinite(stamp_s):
            raise TrackingError(f"frame stamp must be finite, got {stamp_s}")
        if self._stamp_s is not None and stamp_s < self._stamp_s:
            raise TrackingError(
                f"frame stamp {stamp_s} s is earlier than the previous frame's {self._stamp_s} s"
            )
        dt = 0.0 if self._stamp_s is None else stamp_s - self._stamp_s
        self._stamp_s = stamp_s
        for state in self._tracks:
            state.filter.predict(dt)
            state.age += 1
            state.measurement = None
        matches = self._associate(measurements)
        matched_tracks = set()
        for track_index, measurement_index in matches:
            state = self._tracks[track_index]
            measurement = measurements[measurement_index]
            state.filter.update(measurement.x_m, measurement.y_m)
            state.vote.add(measurement.scores)
            state.hits += 1
            state.streak += 1
            state.misses = 0
            state.measurement = measurement_index
            matched_tracks.add(track_index)
        survivors = []
        for index, state in enumerate(self._tracks):
            if index not in matched_tracks:
                state.misses += 1
                state.streak = 0
                if state.id is None or state.misses > self.config.death_misses:
                    continue
            survivors.append(state)
        matched_measurements = {m for _, m in matches}
        for index, measurement in enumerate(measurements):
            if index not in matched_measurements:
                survivors.append(self._born(measurement, index))
        for state in survivors:
            if state.id is None and state.streak >= self.config.birth_hits:
                state.id = self._next_id
                self._next_id += 1
        self._tracks = survivors
        return self.tracks()

    def tracks(self) -> list[Track]:
        """The live tracks after the last update (confirmed by id, then tentative)."""
        confirmed = sorted((s for s in self._tracks if s.id is not None), key=lambda s: s.id or 0)
        tentative = [s for s in self._tracks if s.id is None]
        return [self._view(state) for state in (*confirmed, *tentative)]

    def _born(self, measurement: Measurement, index: int) -> _State:
        vote = TrackVote(self.config.forgetting, self.config.hysteresis)
        vote.add(measurement.scores)
        state = _State(ConstantVelocityFilter(measurement.x_m, measurement.y_m, self.config), vote)
        state.measurement = index
        return state

    def _associate(self, measurements: Sequence[Measurement]) -> list[tuple[int, int]]:
        """(track index, measurement index) pairs within the gate, at least total distance."""
        if not self._tracks or not measurements:
            return []
        # Imported here: scipy.optimize costs about 40 MB that a run without tracks
        # (anything that imports the record schema) should not pay.
        from lcfusion.core.assignment import match_within

        predicted = np.array([state.filter.position for state in self._tracks])
        measured = np.array([(m.x_m, m.y_m) for m in measurements])
        distance = np.hypot(
            predicted[:, None, 0] - measured[None, :, 0],
            predicted[:, None, 1] - measured[None, :, 1],
        )
        return match_within(distance, self.config.gate_m)

    def _view(self, state: _State) -> Track:
        return Track(
            id=state.id,
            position_m=state.filter.position,
            velocity_mps=state.filter.velocity,
            frame=self.frame,
            age=state.age,
            hits=state.hits,
            misses=state.misses,
            measurement=state.measurement,
            label=state.vote.label,
            label_confidence=state.vote.confidence,
        )
