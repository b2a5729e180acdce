"""Tracks against labelled positions: coverage, identities made by linking, id switches."""

from __future__ import annotations

import numpy as np
import pytest

from lcfusion.core.track_coverage import TrackCoverageScorer
from lcfusion.core.tracking import Track


def _track(track_id: int | None, x: float, y: float) -> Track:
    return Track(track_id, (x, y), (0.0, 0.0), "laser", 5, 5, 0, 0, None, 0.0)


def test_a_label_is_covered_by_a_confirmed_track_within_the_radius_only() -> None:
    scorer = TrackCoverageScorer(radius_m=0.15)
    labels = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    scorer.add(labels, [_track(0, 1.1, 0.0), _track(1, 2.3, 0.0), _track(None, 3.0, 0.0)])
    counts = scorer.summary
    assert (counts.labels, counts.covered, counts.identities) == (3, 1, 3)
    assert counts.coverage == pytest.approx(1 / 3)


def test_one_track_covers_at_most_one_label() -> None:
    scorer = TrackCoverageScorer(radius_m=0.15)
    scorer.add(np.array([[1.0, 0.05], [1.0, -0.05]]), [_track(0, 1.0, 0.0)])
    assert scorer.summary.covered == 1


def test_identities_link_scan_to_scan_and_a_new_track_on_one_is_a_switch() -> None:
    scorer = TrackCoverageScorer(radius_m=0.15, link_m=0.3)
    walking = [np.array([[1.0 + 0.1 * k, 0.0], [3.0, 1.0]]) for k in range(6)]
    for k, labels in enumerate(walking):
        # The walker's track is 0 for three scans, then 7 (a switch); the stander keeps 2.
        walker = 0 if k < 3 else 7
        scorer.add(labels, [_track(walker, 1.0 + 0.1 * k, 0.0), _track(2, 3.0, 1.0)])
    counts = scorer.summary
    assert counts.identities == 2
    assert counts.covered == 12
    assert counts.id_switches == 1
    assert counts.tracks == 3


def test_a_label_that_jumps_beyond_the_link_distance_is_a_new_identity() -> None:
    scorer = TrackCoverageScorer(link_m=0.3)
    scorer.add(np.array([[1.0, 0.0]]), [_track(0, 1.0, 0.0)])
    scorer.add(np.array([[2.0, 0.0]]), [_track(0, 2.0, 0.0)])
    assert scorer.summary.identities == 2
    assert scorer.summary.id_switches == 0  # a new identity has no last track


def test_a_scan_without_labels_counts_nothing_and_breaks_the_chains() -> None:
    scorer = TrackCoverageScorer()
    scorer.add(np.array([[1.0, 0.0]]), [_track(0, 1.0, 0.0)])
    scorer.add(np.zeros((0, 2)), [_track(0, 1.0, 0.0)])
    scorer.add(np.array([[1.0, 0.0]]), [_track(0, 1.0, 0.0)])
    assert (scorer.summary.labels, scorer.summary.identities) == (2, 2)
