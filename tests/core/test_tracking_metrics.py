"""Tracks against ground truth: distances to footprints, one-to-one matches, counts that add."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcfusion.core.assignment import match_within
from lcfusion.core.tracking_metrics import (
    TrackingCounts,
    footprint_distances,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_a_point_inside_a_footprint_is_at_zero_and_outside_at_its_edge_distance() -> None:
    points = np.array([[0.5, 0.5], [1.2, 0.5], [1.3, 1.4], [3.0, 0.0]])
    for polygon in (SQUARE, SQUARE[::-1]):  # either winding
        d = footprint_distances([polygon], points, max_m=1.0)
        assert d[0, :3] == pytest.approx([0.0, 0.2, 0.5])
        assert math.isnan(d[0, 3])  # beyond the match distance


def test_one_to_one_matching_takes_the_least_total_distance() -> None:
    distances = np.array([[0.1, 0.2], [0.15, 9.0]])
    assert sorted(match_within(distances, 0.3)) == [(0, 1), (1, 0)]
    assert match_within(np.full((2, 2), 9.0), 0.3) == []


def test_counts_add_up_and_give_the_figures() -> None:
    a = TrackingCounts(frames=2, objects=10, matches=8, misses=2, false_positives=1,
                       switches=1, distance_sum_m=0.8, idtp=7, idfp=2, idfn=3)  # fmt: skip
    total = a + a
    assert total.objects == 20
    assert total.mota == pytest.approx(1.0 - 4 / 10)
    assert total.motp_m == pytest.approx(0.1)
    assert total.idf1 == pytest.approx(28 / 38)
    assert TrackingCounts().mota is None
