"""Tracks scored against ground truth: CLEAR-MOT and identity figures.

Per frame the confirmed tracks (hypotheses) are compared with the objects the laser sees
(ground truth) by the distance from a track's position to an object's floor footprint (0 on
or inside it: a track sits on the faces the laser sees, not at the footprint's centre), a
pair farther apart than the match distance never matching. A
:class:`TrackingAccumulator` (the ``motmetrics`` adapter) turns those frames into the
CLEAR-MOT counts (Bernardin & Stiefelhagen 2008: misses, false positives, id switches,
matched distances) and the identity counts of IDF1 (Ristani et al. 2016); the counts of
scenes add up (identities never cross scenes), and :class:`TrackingCounts` gives MOTA, MOTP
and IDF1 of any sum.

The tracks' labels are scored with the detections they label
(:class:`~lcfusion.core.detection_metrics.DetectionScorer`: ``track_label_accuracy``).

Pure: numpy; positions in one world frame, metres.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lcfusion.core.ground_truth import footprint_distance_m
from lcfusion.core.types import FloatArray

__all__ = [
    "TrackingAccumulator",
    "TrackingCounts",
    "footprint_distances",
]


@dataclass(frozen=True)
class TrackingCounts:
    """Counts over scored frames (they add up over scenes).

    Attributes:
        frames: frames scored.
        objects: object-frames of the ground truth (objects the laser sees, summed).
        matches: matched object-frames (an id switch is one of them).
        misses / false_positives / switches: the other CLEAR-MOT counts.
        distance_sum_m: summed distance of the matches, metres.
        idtp / idfp / idfn: identity true positives, false positives and false negatives.
    """

    frames: int = 0
    objects: int = 0
    matches: int = 0
    misses: int = 0
    false_positives: int = 0
    switches: int = 0
    distance_sum_m: float = 0.0
    idtp: int = 0
    idfp: int = 0
    idfn: int = 0

    def __add__(self, other: TrackingCounts) -> TrackingCounts:
        return TrackingCounts(
            *(
                getattr(self, f.name) + getattr(other, f.name)
                for f in dataclasses.fields(TrackingCounts)
            )
        )

    @property
    def mota(self) -> float | None:
        """1 − (misses + false positives + switches) / objects; ``None`` without objects."""
        if not self.objects:
            return None
        return 1.0 - (self.misses + self.false_positives + self.switches) / self.objects

    @property
    def motp_m(self) -> float | None:
        """Mean distance of the matches, metres; ``None`` without matches."""
        return self.distance_sum_m / self.matches if self.matches else None

    @property
    def idf1(self) -> float | None:
        """2·IDTP / (2·IDTP + IDFP + IDFN); ``None`` when all three are 0."""
        total = 2 * self.idtp + self.idfp + self.idfn
        return 2 * self.idtp / total if total else None

    def headline(self) -> dict[str, float | int | None]:
        """The figures of ``eval sim --json`` (all ``None`` before any frame)."""
        return {
            "mota": self.mota,
            "motp_m": self.motp_m,
            "idf1": self.idf1,
            "id_switches": self.switches if self.frames else None,
        }


class TrackingAccumulator(Protocol):
    """Turns a scene's frames of objects and tracks into :class:`TrackingCounts`."""

    def update(
        self, object_ids: Sequence[str], track_ids: Sequence[int], distances: FloatArray, /
    ) -> None:
        """One frame: the objects' and tracks' ids, and their (M, N) distances (NaN: no
        match possible)."""
        ...

    def counts(self) -> TrackingCounts:
        """The CLEAR-MOT and identity counts of the frames so far."""
        ...


def footprint_distances(
    footprints: Sequence[FloatArray], points: FloatArray, max_m: float
) -> FloatArray:
    """(M, N) distances from each of N points to each of M footprints (0 inside), metres;
    NaN where farther than ``max_m`` (no match)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.full((len(footprints), len(points)), np.nan)
    for i, polygon in enumerate(footprints):
        poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        for j, (x, y) in enumerate(points):
            d = footprint_distance_m(poly, float(x), float(y))
            if d <= max_m:
                out[i, j] = d
    return out
