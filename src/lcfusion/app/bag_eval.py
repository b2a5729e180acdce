"""Laser localisation scored on a bag: how many labelled positions its clusters recall.

:func:`run_bag_eval` clusters every scan it is handed with a
:class:`~lcfusion.core.ports.Localiser` (laser only: no camera, and no extrinsic, so the
camera frame of the ``"thesis"`` features (Y_cam, r) is the laser frame under the thesis
convention, as in ``detect-bag`` without a camera) and matches the clusters' centroids
one-to-one to the scan's labelled positions (:mod:`lcfusion.core.position_recall`). A scan
without labels (a bag without a labels topic, such as a negative bag with nobody in it) is
matched against no positions: each of its clusters is unlabelled, and the recall is ``None``.

A sample that cannot be used (an undecodable or malformed message, a label in another frame,
a scan the localiser rejects) is skipped with a warning naming its topic and index; the run
goes on. The composition root (:func:`lcfusion.app.bootstrap.evaluate_bag`) opens the bag and
hands this service the samples and the localiser.

With a :class:`~lcfusion.core.ports.Tracker`, the clusters of each scan also feed it, and
its confirmed tracks are scored against the labels (:mod:`lcfusion.core.track_coverage`: the
labels a track covers within the radius, and id switches).

Frames and units: centroids, labels and tracks are (x, y) in the laser frame, metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lcfusion.core.clustering import ClusteringConfig
from lcfusion.core.ports import Localiser, Tracker
from lcfusion.core.position_recall import DEFAULT_RADIUS_M, RecallSummary, match_positions
from lcfusion.core.track_coverage import TrackCoverage, TrackCoverageScorer
from lcfusion.core.tracking import Measurement
from lcfusion.core.types import FloatArray, LaserScan
from lcfusion.errors import EvaluationError, LcfusionError

__all__ = ["BagEvalResult", "ScanSample", "run_bag_eval"]


class ScanSample(Protocol):
    """One scan to evaluate, decoded on demand (a bag's scan message and its label message)."""

    @property
    def topic(self) -> str:
        """The scan's topic."""
        ...

    @property
    def index(self) -> int:
        """The scan's position on its topic (0 for the first)."""
        ...

    def decode(self) -> tuple[LaserScan, FloatArray | None]:
        """The scan (laser frame) and its (M, 2) labelled (x, y) positions in metres, or
        ``None`` when nothing labels it; raises a :class:`~lcfusion.errors.LcfusionError`
        when the sample cannot be used."""
        ...


@dataclass(frozen=True)
class BagEvalResult:
    """What :func:`run_bag_eval` found.

    Attributes:
        summary: the counts over every evaluated scan.
        scan_topics: the LaserScan topics evaluated (scans summed over them).
        labels_topic: the topic of the labelled positions, or ``None``.
        clustering: the clustering settings the scans were localised with.
        radius_m: the match radius, metres.
        skipped: samples that could not be used (not in ``summary``).
        warnings: why each skipped sample was skipped, naming its topic and index.
        tracks: the tracks' coverage of the labels, or ``None`` when the run did not track.
    """

    summary: RecallSummary
    scan_topics: tuple[str, ...]
    labels_topic: str | None
    clustering: ClusteringConfig
    radius_m: float
    skipped: int = 0
    warnings: tuple[str, ...] = ()
    tracks: TrackCoverage | None = None

    @property
    def scans(self) -> int:
        """Scans evaluated."""
        return self.summary.scans

    @property
    def labels(self) -> int:
        """Labelled positions over every evaluated scan."""
        return self.summary.labels

    @property
    def recall(self) -> float | None:
        """Labels recalled / labels; ``None`` when no scan had a label."""
        return self.summary.recall

    @property
    def clusters_per_scan(self) -> float | None:
        """Mean clusters per evaluated scan; ``None`` when no scan was evaluated."""
        return self.summary.clusters_per_scan

    @property
    def unlabelled_clusters_per_scan(self) -> float | None:
        """Mean clusters matching no label per evaluated scan; ``None`` without scans."""
        return self.summary.unlabelled_clusters_per_scan

    def as_json(self) -> dict[str, object]:
        """The result as JSON-ready values (counts, rates, topics, settings, warnings; the
        tracks' coverage under ``tracks`` when the run tracked)."""
        document: dict[str, object] = {
            "recall": self.recall,
            "unlabelled_clusters_per_scan": self.unlabelled_clusters_per_scan,
            "clusters_per_scan": self.clusters_per_scan,
            "scans": self.scans,
            "labels": self.labels,
            "recalled": self.summary.recalled,
            "clusters": self.summary.clusters,
            "unlabelled_clusters": self.summary.unlabelled,
            "skipped": self.skipped,
            "scan_topics": list(self.scan_topics),
            "labels_topic": self.labels_topic,
            "radius_m": self.radius_m,
            "clustering": self.clustering.model_dump(),
            "warnings": list(self.warnings),
        }
        if self.tracks is not None:
            document["tracks"] = self.tracks.as_json()
        return document


def _centroids_xy(
    scan: LaserScan, localiser: Localiser, clustering: ClusteringConfig
) -> FloatArray:
    """(N, 2) laser-frame (x, y) centroids of the scan's clusters, metres."""
    clusters = localiser(scan, None, None, clustering)
    return np.array([c.centroid_laser_m[:2] for c in clusters], dtype=np.float64).reshape(-1, 2)


def _measurements(centroids: FloatArray) -> list[Measurement]:
    return [Measurement(float(x), float(y)) for x, y in centroids]


def run_bag_eval(
    samples: Iterable[ScanSample],
    localiser: Localiser,
    clustering: ClusteringConfig,
    scan_topics: Sequence[str],
    labels_topic: str | None = None,
    radius_m: float = DEFAULT_RADIUS_M,
    tracker: Tracker | None = None,
) -> BagEvalResult:
    """Localise every sample's scan and score its clusters (and tracks) against its labels.

    Args:
        samples: the scans to evaluate, with their labels (see :class:`ScanSample`).
        localiser: scan → clusters (e.g. ``lcfusion.app.localisation.localiser_for``'s).
        clustering: the clustering settings handed to ``localiser``.
        scan_topics: the topics the samples come from (reported in the result).
        labels_topic: the topic of the labels, or ``None`` (reported in the result).
        radius_m: the largest centroid-to-label (and track-to-label) distance of a match,
            metres.
        tracker: follows the clusters scan by scan, its tracks scored against the labels;
            ``None`` for clusters only.

    Raises:
        EvaluationError: a radius that is not a positive finite distance.
    """
    if not (math.isfinite(radius_m) and radius_m > 0.0):
        raise EvaluationError(f"radius_m must be a positive finite distance, got {radius_m}")
    summary = RecallSummary()
    warnings: list[str] = []
    coverage = TrackCoverageScorer(radius_m) if tracker is not None else None
    for sample in samples:
        try:
            scan, labels = sample.decode()
            centroids = _centroids_xy(scan, localiser, clustering)
            counts = match_positions(
                centroids, labels if labels is not None else np.zeros((0, 2)), radius_m
            )
            tracks = (
                None if tracker is None else tracker.update(scan.stamp_s, _measurements(centroids))
            )
        except LcfusionError as err:
            warnings.append(f"skipped message {sample.index} of {sample.topic}: {err}")
            continue
        summary = summary.add(counts)
        if coverage is not None and tracks is not None and labels is not None:
            coverage.add(labels, tracks)
    return BagEvalResult(
        summary=summary,
        scan_topics=tuple(scan_topics),
        labels_topic=labels_topic,
        clustering=clustering,
        radius_m=radius_m,
        skipped=len(warnings),
        warnings=tuple(warnings),
        tracks=None if coverage is None else coverage.summary,
    )
