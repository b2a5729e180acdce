"""Recall of labelled positions by a scan's clusters (localisation scored against point labels).

Some real data labels where the objects are, not which beams belong to them: the leg_tracker
bags give, per scan, the (x, y) of every annotated leg in the laser frame. A scan is scored by
matching its cluster centroids to those positions **one-to-one** within a radius:

* a label is *recalled* when a cluster centroid lies within ``radius_m`` of it and that
  cluster is not already matched to another label;
* a cluster matching no label is *unlabelled*: a cluster on something that was not annotated
  (a wall, furniture; on a bag without people, every cluster).

One-to-one because the question is whether localisation *separates* the labelled objects.
Two legs merged into one cluster whose centroid lies between them recall at most one label
(the other is a miss), and one leg split into two clusters leaves one of them unlabelled.
Nearest-neighbour counting would score both cases as perfect.

The matching is a maximum matching within the radius and, among those, the one of least total
distance (:func:`scipy.optimize.linear_sum_assignment` on the Euclidean distances, with pairs
beyond the radius priced so that no such pair is ever preferred to a pair within it).

Frames and units: every position is (x, y) in the laser frame (X forward, Y left), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from lcfusion.core.assignment import match_within
from lcfusion.core.types import FloatArray
from lcfusion.errors import EvaluationError

__all__ = [
    "DEFAULT_RADIUS_M",
    "RecallSummary",
    "ScanRecall",
    "match_positions",
]

#: Default match radius, metres: about a leg's diameter, so a centroid on the leg counts.
DEFAULT_RADIUS_M = 0.15


@dataclass(frozen=True)
class ScanRecall:
    """One scan's counts.

    Attributes:
        labels: labelled positions in the scan.
        recalled: labels matched one-to-one by a cluster centroid within the radius.
        clusters: clusters in the scan.
        unlabelled: clusters matched to no label.
    """

    labels: int
    recalled: int
    clusters: int
    unlabelled: int


def _positions(values: ArrayLike, name: str) -> FloatArray:
    """``values`` as a finite (K, 2) float array of (x, y), metres."""
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 2))
    if array.ndim != 2 or array.shape[1] != 2:
        raise EvaluationError(f"{name} must be (K, 2) x, y positions, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = array[~np.all(np.isfinite(array), axis=1)][0].tolist()
        raise EvaluationError(f"{name} must be finite, got the position {bad}")
    return array


def match_positions(
    centroids_m: ArrayLike, labels_m: ArrayLike, radius_m: float = DEFAULT_RADIUS_M
) -> ScanRecall:
    """Match one scan's cluster centroids to its labelled positions, one-to-one.

    Args:
        centroids_m: (N, 2) cluster centroids (x, y), laser frame, metres; N may be 0.
        labels_m: (M, 2) labelled positions (x, y), same frame, metres; M may be 0.
        radius_m: the largest centroid-to-label distance of a match, metres.

    Returns:
        The scan's counts: labels, labels recalled, clusters, clusters matching no label.

    Raises:
        EvaluationError: positions that are not (K, 2) or not finite, or a radius that is not
            a positive finite number.
    """
    if not (math.isfinite(radius_m) and radius_m > 0.0):
        raise EvaluationError(f"radius_m must be a positive finite distance, got {radius_m}")
    clusters = _positions(centroids_m, "cluster centroids")
    labels = _positions(labels_m, "labelled positions")
    n_clusters, n_labels = clusters.shape[0], labels.shape[0]
    distance = np.hypot(
        clusters[:, None, 0] - labels[None, :, 0], clusters[:, None, 1] - labels[None, :, 1]
    )
    recalled = len(match_within(distance, radius_m))
    return ScanRecall(n_labels, recalled, n_clusters, n_clusters - recalled)


@dataclass(frozen=True)
class RecallSummary:
    """Counts summed over scans (start from ``RecallSummary()``, then :meth:`add` each scan).

    Attributes:
        scans: scans scored.
        labels: labelled positions over every scan.
        recalled: labels recalled over every scan.
        clusters: clusters over every scan.
        unlabelled: clusters matched to no label over every scan.
    """

    scans: int = 0
    labels: int = 0
    recalled: int = 0
    clusters: int = 0
    unlabelled: int = 0

    def add(self, scan: ScanRecall) -> RecallSummary:
        """This summary with one more scan's counts."""
        return RecallSummary(
            self.scans + 1,
            self.labels + scan.labels,
            self.recalled + scan.recalled,
            self.clusters + scan.clusters,
            self.unlabelled + scan.unlabelled,
        )

    @property
    def recall(self) -> float | None:
        """Recalled / labels over every scan; ``None`` when no scan had a label."""
        return self.recalled / self.labels if self.labels else None

    @property
    def clusters_per_scan(self) -> float | None:
        """Mean clusters per scan; ``None`` before any scan."""
        return self.clusters / self.scans if self.scans else None

    @property
    def unlabelled_clusters_per_scan(self) -> float | None:
        """Mean clusters matching no label per scan; ``None`` before any scan."""
        return self.unlabelled / self.scans if self.scans else None
