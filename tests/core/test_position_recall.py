"""One-to-one matching of cluster centroids to labelled positions, and its summary over scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.core.position_recall import (
    DEFAULT_RADIUS_M,
    RecallSummary,
    ScanRecall,
    match_positions,
)
from lcfusion.errors import EvaluationError

LEGS = np.array([[1.0, 0.2], [1.0, -0.2], [3.0, 1.5]])


def test_clusters_on_every_label_recall_all_and_leave_none_unlabelled() -> None:
    assert match_positions(LEGS + 0.01, LEGS) == ScanRecall(3, 3, 3, 0)


def test_a_cluster_beyond_the_radius_recalls_nothing_and_is_unlabelled() -> None:
    counts = match_positions([[1.2, 0.2]], [[1.0, 0.2]])  # 0.2 m off, radius 0.15 m
    assert counts == ScanRecall(labels=1, recalled=0, clusters=1, unlabelled=1)


def test_a_cluster_exactly_at_the_radius_is_a_match() -> None:
    assert match_positions([[1.25, 0.0]], [[1.0, 0.0]], radius_m=0.25).recalled == 1


def test_two_legs_merged_into_one_cluster_between_them_recall_one_of_two() -> None:
    counts = match_positions([[1.0, 0.0]], [[1.0, 0.1], [1.0, -0.1]])
    assert counts == ScanRecall(labels=2, recalled=1, clusters=1, unlabelled=0)
    summary = RecallSummary().add(counts)
    assert summary.recall == 0.5


def test_one_leg_split_into_two_clusters_leaves_one_unlabelled() -> None:
    counts = match_positions([[1.0, 0.05], [1.0, -0.05]], [[1.0, 0.0]])
    assert counts == ScanRecall(labels=1, recalled=1, clusters=2, unlabelled=1)


def test_the_assignment_maximises_matches_where_greedy_nearest_would_lose_one() -> None:
    # Cluster 0 is nearest label 0, but only cluster 0 reaches label 1: greedy nearest-first
    # pairing (cluster 0 with label 0) would leave label 1 unrecalled.
    clusters = [[0.0, 0.0], [-0.14, 0.0]]
    labels = [[-0.01, 0.0], [0.12, 0.0]]
    assert match_positions(clusters, labels).recalled == 2


def test_no_clusters_recall_nothing() -> None:
    assert match_positions(np.zeros((0, 2)), LEGS) == ScanRecall(3, 0, 0, 0)


def test_no_labels_leave_every_cluster_unlabelled() -> None:
    assert match_positions(LEGS, np.zeros((0, 2))) == ScanRecall(0, 0, 3, 3)


def test_an_empty_scan_counts_zero_everywhere() -> None:
    assert match_positions([], []) == ScanRecall(0, 0, 0, 0)


@pytest.mark.parametrize("radius", [0.0, -0.1, math.inf, math.nan])
def test_a_radius_that_is_not_a_positive_distance_is_rejected(radius: float) -> None:
    with pytest.raises(EvaluationError, match=f"radius_m .* got {radius}"):
        match_positions(LEGS, LEGS, radius)


def test_positions_that_are_not_x_y_pairs_are_rejected_with_their_shape() -> None:
    with pytest.raises(EvaluationError, match=r"cluster centroids .* shape \(3, 3\)"):
        match_positions(np.zeros((3, 3)), LEGS)


def test_a_non_finite_label_is_rejected_naming_it() -> None:
    with pytest.raises(EvaluationError, match=r"labelled positions .* \[1.0, nan\]"):
        match_positions(LEGS, [[1.0, math.nan]])


def test_the_summary_sums_scans_and_averages_clusters_per_scan() -> None:
    summary = RecallSummary()
    for counts in (ScanRecall(2, 1, 5, 4), ScanRecall(1, 1, 3, 2), ScanRecall(0, 0, 4, 4)):
        summary = summary.add(counts)
    assert summary == RecallSummary(scans=3, labels=3, recalled=2, clusters=12, unlabelled=10)
    assert summary.recall == pytest.approx(2 / 3)
    assert summary.clusters_per_scan == 4.0
    assert summary.unlabelled_clusters_per_scan == pytest.approx(10 / 3)


def test_recall_is_undefined_without_labels_and_rates_without_scans() -> None:
    assert RecallSummary().add(ScanRecall(0, 0, 2, 2)).recall is None
    empty = RecallSummary()
    assert (empty.recall, empty.clusters_per_scan, empty.unlabelled_clusters_per_scan) == (
        None,
        None,
        None,
    )


def test_the_default_radius_is_fifteen_centimetres() -> None:
    assert DEFAULT_RADIUS_M == 0.15
