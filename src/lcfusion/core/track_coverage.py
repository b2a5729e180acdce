"""Tracks scored against labelled positions: how many labels a track covers, and id switches.

Per scan, the labelled positions (e.g. the legs the leg_tracker bags label) are matched
one-to-one to the confirmed tracks within ``radius_m`` (Hungarian, least total distance): a
matched label is *covered*. Labels carry no identity, so one is made: a label continues the
identity of the previous scan's label it is matched to (one-to-one, within ``link_m``), else it
starts a new one. An *id switch* is a covered label whose track is not the track that covered
its identity last (the CLEAR-MOT definition, Bernardin & Stiefelhagen 2008). Positions in one
frame (the laser's), metres.

Pure: numpy and scipy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lcfusion.core.assignment import match_within
from lcfusion.core.tracking import Track
from lcfusion.core.types import FloatArray
from lcfusion.errors import EvaluationError

__all__ = ["TrackCoverage", "TrackCoverageScorer"]


@dataclass(frozen=True)
class TrackCoverage:
    """The counts over every scored scan.

    Attributes:
        labels: labelled positions.
        covered: labels matched to a confirmed track within the radius.
        id_switches: covered labels whose track differs from their identity's last one.
        identities: label identities made (chains of labels linked scan to scan).
        tracks: distinct confirmed track ids that covered a label.
    """

    labels: int = 0
    covered: int = 0
    id_switches: int = 0
    identities: int = 0
    tracks: int = 0

    @property
    def coverage(self) -> float | None:
        """Covered / labels; ``None`` without labels."""
        return self.covered / self.labels if self.labels else None

    def as_json(self) -> dict[str, object]:
        """JSON-ready counts and the coverage."""
        return {
            "coverage": self.coverage,
            "labels": self.labels,
            "covered": self.covered,
            "id_switches": self.id_switches,
            "identities": self.identities,
            "tracks": self.tracks,
        }


def _one_to_one(a: FloatArray, b: FloatArray, radius_m: float) -> list[tuple[int, int]]:
    """Pairs (i, j) of rows of ``a`` and ``b`` within ``radius_m``, one-to-one, least total
    distance."""
    distance = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    return match_within(distance, radius_m)


class TrackCoverageScorer:
    """Adds up :class:`TrackCoverage` scan by scan (see the module docstring).

    Args:
        radius_m: the largest label-to-track distance of a match, metres.
        link_m: the largest distance a label moves from one scan to the next and keeps its
            identity, metres.
    """

    def __init__(self, radius_m: float = 0.15, link_m: float = 0.3) -> None:
        if not (math.isfinite(radius_m) and radius_m > 0.0 and math.isfinite(link_m)):
            msg = f"radius_m and link_m must be positive distances, got {radius_m}, {link_m}"
            raise EvaluationError(msg)
        self._radius_m = radius_m
        self._link_m = link_m
        self._previous = np.zeros((0, 2))
        self._previous_ids: list[int] = []
        self._last_track: dict[int, int] = {}
        self._track_ids: set[int] = set()
        self._counts = TrackCoverage()

    @property
    def summary(self) -> TrackCoverage:
        """The counts so far."""
        return self._counts

    def add(self, labels: FloatArray, tracks: Sequence[Track]) -> None:
        """Score one scan: its (M, 2) labelled positions and the live tracks after it (only
        confirmed ones count)."""
        labels = np.asarray(labels, dtype=np.float64).reshape(-1, 2)
        ids = [-1] * len(labels)
        for now, before in _one_to_one(labels, self._previous, self._link_m):
            ids[now] = self._previous_ids[before]
        made = 0
        for index, identity in enumerate(ids):
            if identity < 0:
                ids[index] = self._counts.identities + made
                made += 1
        confirmed = [t for t in tracks if t.id is not None]
        positions = np.array([t.position_m for t in confirmed], dtype=np.float64).reshape(-1, 2)
        covered = switches = 0
        for label_index, track_index in _one_to_one(labels, positions, self._radius_m):
            track_id = confirmed[track_index].id
            assert track_id is not None
            identity = ids[label_index]
            last = self._last_track.get(identity)
            switches += last is not None and last != track_id
            self._last_track[identity] = track_id
            self._track_ids.add(track_id)
            covered += 1
        self._previous, self._previous_ids = labels, ids
        c = self._counts
        self._counts = TrackCoverage(
            labels=c.labels + len(labels),
            covered=c.covered + covered,
            id_switches=c.id_switches + switches,
            identities=c.identities + made,
            tracks=len(self._track_ids),
        )
