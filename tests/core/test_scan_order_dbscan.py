"""The scan-order DBSCAN shortcut gives scikit-learn's labels whenever it answers at all."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.cluster import DBSCAN

import lcfusion.core.scan_order_dbscan as scan_order
from lcfusion.core.fast_dbscan import fast_dbscan_labels
from lcfusion.core.scan_order_dbscan import MAX_CHAIN_CHECKS, scan_order_labels


def _sklearn(features: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    labels: np.ndarray = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree").fit_predict(
        features
    )
    return labels


@st.composite
def _scan_like(draw: st.DrawFn) -> np.ndarray:
    """(Y, r)-like features in scan order: objects as random walks, gaps, stray returns."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pieces = []
    for _ in range(draw(st.integers(1, 8))):
        n = draw(st.integers(1, 60))
        start = rng.uniform(-3.0, 3.0, size=2)
        step = draw(st.floats(0.005, 0.12))
        pieces.append(start + np.cumsum(rng.normal(0.0, step, size=(n, 2)), axis=0))
    return np.ascontiguousarray(np.concatenate(pieces))


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_scan_like(), st.sampled_from([0.03, 0.1, 0.25]), st.integers(2, 5))
def test_shortcut_labels_equal_sklearn_on_scan_like_points(
    features: np.ndarray, eps: float, min_samples: int
) -> None:
    labels = scan_order_labels(features, eps, min_samples)
    if labels is not None:
        np.testing.assert_array_equal(labels, _sklearn(features, eps, min_samples))


def test_wall_behind_a_thin_pole_stays_one_cluster(monkeypatch: pytest.MonkeyPatch) -> None:
    # Scan order: wall, pole (in front), wall. The pole splits the wall's core points into two
    # chains, but the wall's points either side of it are 0.06 apart (eps 0.07): scikit-learn
    # makes one wall cluster, which the shortcut finds by checking the chains point by point.
    wall_y = np.round(np.arange(0.0, 0.52, 0.02), 2)
    left, right = wall_y[wall_y < 0.23], wall_y[wall_y > 0.27]
    pole = np.column_stack([[0.24, 0.25, 0.26], np.ones(3)])
    features = np.ascontiguousarray(
        np.concatenate(
            [
                np.column_stack([left, np.full(left.size, 2.0)]),
                pole,
                np.column_stack([right, np.full(right.size, 2.0)]),
            ]
        )
    )
    labels = scan_order_labels(features, 0.07, 3)
    assert labels is not None
    np.testing.assert_array_equal(labels, _sklearn(features, 0.07, 3))
    assert labels.tolist() == [0] * left.size + [1] * 3 + [0] * right.size
    monkeypatch.setattr(scan_order, "MAX_CHAIN_CHECKS", 0)
    assert scan_order_labels(features, 0.07, 3) is None


def test_chains_whose_boxes_touch_but_points_do_not_stay_apart(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # An L of two strokes: their boxes come 0.05 and 0.07 apart (< eps), their nearest points
    # √(0.05² + 0.07²) ≈ 0.086 (> eps).
    first = np.column_stack([np.linspace(0.0, 0.3, 11), np.zeros(11)])
    second = np.column_stack([np.full(11, 0.35), np.linspace(0.07, 0.37, 11)])
    features = np.ascontiguousarray(np.concatenate([first, second]))
    labels = scan_order_labels(features, 0.08, 3)
    assert labels is not None
    np.testing.assert_array_equal(labels, _sklearn(features, 0.08, 3))
    assert labels.tolist() == [0] * 11 + [1] * 11
    # The boxes did come within eps: with no point-against-point check allowed it declines.
    monkeypatch.setattr(scan_order, "MAX_CHAIN_CHECKS", 0)
    assert scan_order_labels(features, 0.08, 3) is None


def test_border_point_goes_to_the_lowest_numbered_cluster() -> None:
    # A lone point within eps of core points of two clusters belongs to the first one.
    left = np.column_stack([np.linspace(0.0, 0.2, 5), np.zeros(5)])
    right = left + np.array([0.5, 0.0])
    bridge = [[0.35, 0.0]]
    features = np.ascontiguousarray(np.concatenate([right, bridge, left]))
    labels = scan_order_labels(features, 0.16, 3)
    assert labels is not None
    np.testing.assert_array_equal(labels, _sklearn(features, 0.16, 3))
    assert labels[5] == 0


def test_declines_instead_of_guessing(monkeypatch: pytest.MonkeyPatch) -> None:
    # Many short chains packed together: more candidate chain pairs than it will check.
    rng = np.random.default_rng(3)
    features = rng.uniform(0.0, 0.4, size=(200, 2))
    assert scan_order_labels(features, 0.05, 3) is None
    # ... and the public function still answers, by the general method.
    np.testing.assert_array_equal(
        fast_dbscan_labels(features, 0.05, 3), _sklearn(features, 0.05, 3)
    )
    monkeypatch.setattr(scan_order, "MAX_CHAIN_CHECKS", 10**6)
    labels = scan_order_labels(features, 0.05, 3)
    assert labels is not None
    np.testing.assert_array_equal(labels, _sklearn(features, 0.05, 3))
    assert MAX_CHAIN_CHECKS < 10**6


@pytest.mark.parametrize("min_samples", [1, 6, 12])
def test_declines_min_samples_outside_its_range(min_samples: int) -> None:
    features = np.column_stack([np.linspace(0.0, 1.0, 40), np.ones(40)])
    assert scan_order_labels(features, 0.1, min_samples) is None


def test_all_noise_and_all_one_cluster() -> None:
    spread = np.column_stack([np.arange(10.0), np.zeros(10)])
    labels = scan_order_labels(spread, 0.5, 2)
    assert labels is not None
    assert labels.tolist() == [-1] * 10
    dense = np.column_stack([np.linspace(0.0, 0.1, 10), np.zeros(10)])
    labels = scan_order_labels(dense, 0.5, 3)
    assert labels is not None
    assert labels.tolist() == [0] * 10
