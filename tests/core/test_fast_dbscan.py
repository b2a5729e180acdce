"""The fast DBSCAN backend gives scikit-learn's labels exactly; the breakpoint mode segments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.cluster import DBSCAN
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL, wall_segment_scan
from tests.point_sets import GRID_POINTS, REAL_POINTS
from tests.real_scans import real_scans

from lcfusion.core.clustering import (
    ClusteringConfig,
    cluster_features,
    cluster_labels,
    localise,
)
from lcfusion.core.fast_dbscan import breakpoint_labels, fast_dbscan_labels, neighbour_pairs
from lcfusion.core.geometry import laser_to_camera, scan_to_points
from lcfusion.core.types import Extrinsic, LaserScan
from lcfusion.errors import ClusteringError


def _sklearn(features: np.ndarray, eps: float, min_samples: int, algorithm: str) -> np.ndarray:
    labels: np.ndarray = DBSCAN(eps=eps, min_samples=min_samples, algorithm=algorithm).fit_predict(
        features
    )
    return labels


def _brute_pairs(features: np.ndarray, eps: float) -> set[tuple[int, int]]:
    diff = features[:, None, :] - features[None, :, :]
    d2 = np.zeros(diff.shape[:2])
    for k in range(features.shape[1]):
        d2 += diff[:, :, k] * diff[:, :, k]
    i, j = np.nonzero(np.triu(d2 <= eps * eps, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _as_set(i: np.ndarray, j: np.ndarray) -> set[tuple[int, int]]:
    return {(min(a, b), max(a, b)) for a, b in zip(i.tolist(), j.tolist(), strict=True)}


@pytest.mark.slow
@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    GRID_POINTS,
    st.sampled_from([0.125, 0.25, 0.375, 0.5, 1.0]),
    st.integers(1, 6),
)
def test_labels_equal_sklearn_with_exact_ties_and_duplicates(
    features: np.ndarray, eps: float, min_samples: int
) -> None:
    expected = _sklearn(features, eps, min_samples, "auto") if len(features) else []
    np.testing.assert_array_equal(fast_dbscan_labels(features, eps, min_samples), expected)


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(REAL_POINTS, st.floats(0.01, 2.0), st.integers(1, 6))
def test_labels_equal_sklearn_kd_tree_on_random_floats(
    features: np.ndarray, eps: float, min_samples: int
) -> None:
    # kd_tree is what "auto" picks from 12 points on; below that "auto" means brute force,
    # whose ‖a‖² − 2a·b + ‖b‖² rounding is the documented difference tested further down.
    expected = _sklearn(features, eps, min_samples, "kd_tree") if len(features) else []
    np.testing.assert_array_equal(fast_dbscan_labels(features, eps, min_samples), expected)


@settings(max_examples=300, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(0, 80), st.integers(1, 3)),
        elements=st.integers(-16, 16).map(lambda k: k / 4.0),
    ),
    st.sampled_from([0.25, 0.5, 1.0]),
)
def test_grid_and_sweep_find_exactly_the_brute_force_pairs(
    features: np.ndarray, eps: float
) -> None:
    expected = _brute_pairs(features, eps) if len(features) else set()
    for method in ("grid", "sweep", "auto"):
        i, j = neighbour_pairs(features, eps, method)  # type: ignore[arg-type]
        assert i.size == len(expected), method
        assert _as_set(i, j) == expected, method


@settings(max_examples=200, deadline=None)
@given(
    arrays(
        np.float64,
        st.tuples(st.integers(1, 60), st.integers(1, 3)),
        elements=st.floats(-2.0, 2.0, allow_nan=False),
    ),
    st.floats(0.05, 1.0),
    st.integers(1, 6),
)
def test_labels_equal_sklearn_in_one_and_three_dimensions(
    features: np.ndarray, eps: float, min_samples: int
) -> None:
    expected = _sklearn(features, eps, min_samples, "kd_tree")
    np.testing.assert_array_equal(fast_dbscan_labels(features, eps, min_samples), expected)


def _random_scan_features(rng: np.random.Generator) -> np.ndarray:
    """(Y, r) thesis features of a random scan: walls, objects, dropouts, duplicated beams."""
    n = int(rng.integers(20, 400))
    bearings = np.linspace(-np.pi / 2, np.pi / 2, n)
    ranges = np.full(n, rng.uniform(1.0, 8.0))
    for _ in range(int(rng.integers(0, 8))):
        lo = int(rng.integers(0, n))
        ranges[lo : lo + int(rng.integers(1, 40))] = rng.uniform(0.3, 8.0)
    ranges += rng.normal(0.0, rng.choice([0.0, 0.005, 0.03]), n)
    if rng.random() < 0.3:  # quantised ranges: exact duplicates and ties
        ranges = np.round(ranges / 0.02) * 0.02
    keep = rng.random(n) > rng.uniform(0.0, 0.3)
    features = np.stack([ranges * np.sin(bearings), ranges], axis=1)[keep]
    if rng.random() < 0.2:
        features = np.concatenate([features, features[: len(features) // 4]])
    return features


@pytest.mark.slow
def test_thousands_of_random_scans_cluster_exactly_as_sklearn() -> None:
    rng = np.random.default_rng(20260912)
    for trial in range(1500):
        features = _random_scan_features(rng)
        eps = float(rng.choice([0.02, 0.05, 0.1, 0.2, 0.5]))
        min_samples = int(rng.integers(1, 7))
        np.testing.assert_array_equal(
            fast_dbscan_labels(features, eps, min_samples),
            _sklearn(features, eps, min_samples, "auto"),
            err_msg=f"trial {trial}: eps={eps}, min_samples={min_samples}",
        )


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-1e6, 1e6),
    st.floats(1e-4, 1e-2),
    st.lists(st.tuples(st.integers(-40, 40), st.integers(-40, 40)), min_size=2, max_size=60),
)
def test_pairs_are_complete_far_from_the_origin_with_a_tiny_eps(
    offset: float, eps: float, steps: list[tuple[int, int]]
) -> None:
    # Coordinates ~1e6 with eps ~1e-3: the grid's cell index and the sweep's window carry
    # rounding errors that the margins must cover.
    features = offset + np.asarray(steps, dtype=np.float64) * (eps / 3.0)
    expected = _brute_pairs(features, eps)
    for method in ("grid", "sweep"):
        assert _as_set(*neighbour_pairs(features, eps, method)) == expected, method  # type: ignore[arg-type]


def test_border_point_goes_to_the_first_cluster_that_reaches_it() -> None:
    # Two dense groups; the point at x = 1.0 is within eps of a core point of each group but
    # is not core itself. scikit-learn numbers the clusters by their lowest core index and
    # the border point joins the lower-numbered one — here the group listed second.
    left = [[0.0, 0.0], [0.2, 0.0], [0.4, 0.0], [0.6, 0.0]]
    right = [[1.4, 0.0], [1.6, 0.0], [1.8, 0.0], [2.0, 0.0]]
    border = [[1.0, 0.0]]
    features = np.array(right + left + border)
    labels = fast_dbscan_labels(features, 0.4, 3)
    np.testing.assert_array_equal(labels, _sklearn(features, 0.4, 3, "auto"))
    assert labels[-1] == labels[0] == 0  # the right group's cluster, numbered first
    reordered = np.array(left + right + border)
    labels = fast_dbscan_labels(reordered, 0.4, 3)
    assert labels[-1] == labels[0] == 0  # now the left group is first
    np.testing.assert_array_equal(labels, _sklearn(reordered, 0.4, 3, "auto"))


def test_points_exactly_eps_apart_are_neighbours() -> None:
    features = np.array([[0.0, 0.0], [0.3, 0.0], [0.6, 0.0], [0.0, 5.0]])
    np.testing.assert_array_equal(fast_dbscan_labels(features, 0.3, 2), [0, 0, 0, -1])
    np.testing.assert_array_equal(_sklearn(features, 0.3, 2, "kd_tree"), [0, 0, 0, -1])


def test_documented_difference_sklearn_brute_rounding_near_eps() -> None:
    # For fewer than 12 points, algorithm="auto" makes scikit-learn use brute force with
    # squared distances expanded as ‖a‖² − 2a·b + ‖b‖², which rounds differently from
    # (a − b)² far from the origin. These two points are eps apart to 13 digits: not
    # neighbours for the exact test (and for scikit-learn's kd-tree), neighbours for brute.
    features = np.array(
        [[33.66327592946544, -2.302132862361297], [33.76196084030085, -2.2859684454708167]]
    )
    assert fast_dbscan_labels(features, 0.1, 2).tolist() == [-1, -1]
    assert _sklearn(features, 0.1, 2, "kd_tree").tolist() == [-1, -1]
    assert _sklearn(features, 0.1, 2, "brute").tolist() == [0, 0]


@pytest.mark.parametrize(
    ("eps", "min_samples", "features", "message"),
    [
        (0.0, 3, np.zeros((3, 2)), "eps must be positive"),
        (float("nan"), 3, np.zeros((3, 2)), "eps must be positive"),
        (0.1, 0, np.zeros((3, 2)), "min_samples must be at least 1"),
        (0.1, 3, np.zeros(3), "features must be"),
        (0.1, 3, np.array([[0.0, np.inf]]), "NaN or inf"),
    ],
)
def test_invalid_inputs_raise(
    eps: float, min_samples: int, features: np.ndarray, message: str
) -> None:
    with pytest.raises(ClusteringError, match=message):
        fast_dbscan_labels(features, eps, min_samples)


def test_empty_and_single_point_inputs() -> None:
    assert fast_dbscan_labels(np.zeros((0, 2)), 0.1, 1).size == 0
    assert fast_dbscan_labels(np.zeros((1, 2)), 0.1, 1).tolist() == [0]
    assert fast_dbscan_labels(np.zeros((1, 2)), 0.1, 2).tolist() == [-1]


def test_localise_fast_and_sklearn_backends_give_the_same_clusters() -> None:
    scan = wall_segment_scan([(1.5, -2.0, 2.0), (3.0, -15.0, 15.0), (2.0, 30.0, 40.0)])
    fast = localise(scan, LASER_TO_OPTICAL, CAMERA, ClusteringConfig(backend="fast"))
    reference = localise(scan, LASER_TO_OPTICAL, CAMERA, ClusteringConfig(backend="sklearn"))
    assert len(fast) == len(reference) == 4
    for a, b in zip(fast, reference, strict=True):
        np.testing.assert_array_equal(a.beam_index, b.beam_index)
        assert (a.label, a.nearest_m, a.pixel_span_u) == (b.label, b.nearest_m, b.pixel_span_u)


def test_fast_is_the_default_backend() -> None:
    assert ClusteringConfig().backend == "fast"


# --- breakpoint segmentation (not DBSCAN) -------------------------------------------------


def test_breakpoint_splits_where_consecutive_points_jump() -> None:
    x = np.array([0.0, 0.05, 0.1, 0.5, 0.55, 0.6, 0.65, 2.0])
    features = np.stack([x, np.zeros_like(x)], axis=1)
    np.testing.assert_array_equal(breakpoint_labels(features, 0.1, 1), [0, 0, 0, 1, 1, 1, 1, 2])
    np.testing.assert_array_equal(breakpoint_labels(features, 0.1, 3), [0, 0, 0, 1, 1, 1, 1, -1])


def test_breakpoint_follows_scan_order_unlike_dbscan() -> None:
    # The first and last points coincide: DBSCAN joins them, breakpoints never look back.
    features = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    assert breakpoint_labels(features, 0.1, 1).tolist() == [0, 1, 2]
    assert fast_dbscan_labels(features, 0.1, 1).tolist() == [0, 1, 0]


def test_breakpoint_backend_segments_a_scan_into_its_objects() -> None:
    scan = wall_segment_scan([(4.0, 20.0, 26.0), (2.0, -5.0, 5.0)])
    clusters = localise(scan, LASER_TO_OPTICAL, CAMERA, ClusteringConfig(backend="breakpoint"))
    assert [c.n_points for c in clusters] == [21, 13]


def test_breakpoint_rejects_invalid_parameters() -> None:
    with pytest.raises(ClusteringError, match="min_points must be at least 1"):
        breakpoint_labels(np.zeros((2, 2)), 0.1, 0)
    with pytest.raises(ClusteringError, match="eps must be positive"):
        breakpoint_labels(np.zeros((2, 2)), -1.0, 1)
    assert breakpoint_labels(np.zeros((0, 2)), 0.1, 1).size == 0


# --- every real scan of the shared data ---------------------------------------------------


def _features(scan: LaserScan, features: str) -> np.ndarray:
    extrinsic = Extrinsic.thesis()
    points = scan_to_points(scan)
    return cluster_features(
        points, laser_to_camera(points.xyz_m, extrinsic), features, extrinsic.convention
    )


@pytest.mark.slow
def test_every_real_scan_clusters_exactly_as_sklearn(shared_data: Path) -> None:
    scans = real_scans(shared_data)
    assert len(scans) > 5000  # 1756 CARMEN scans and 3679 bag scans
    fast, reference = ClusteringConfig(backend="fast"), ClusteringConfig(backend="sklearn")
    for index, (source, scan) in enumerate(scans):
        features = _features(scan, "thesis")
        np.testing.assert_array_equal(
            cluster_labels(features, fast),
            cluster_labels(features, reference),
            err_msg=f"{source} scan {index}",
        )


@pytest.mark.slow
@pytest.mark.parametrize(("eps", "min_samples"), [(0.05, 1), (0.3, 5)])
def test_sampled_real_scans_in_xy_features_cluster_exactly_as_sklearn(
    shared_data: Path, eps: float, min_samples: int
) -> None:
    scans = real_scans(shared_data)[::25]
    for index, (source, scan) in enumerate(scans):
        features = _features(scan, "xy")
        np.testing.assert_array_equal(
            fast_dbscan_labels(features, eps, min_samples),
            _sklearn(features, eps, min_samples, "auto"),
            err_msg=f"{source} scan {index * 25}",
        )


@pytest.mark.parametrize("spread", [0.0, 1e-3, 5.0])
def test_auto_pairs_are_exact_whether_it_sweeps_or_falls_back_to_the_grid(spread: float) -> None:
    # spread 0: every point at one range (a round room), the sweep along axis 1 would propose
    # all N² pairs, so "auto" takes the grid; spread 5: ranges spread out, "auto" sweeps.
    rng = np.random.default_rng(int(spread * 1000))
    features = np.stack([rng.uniform(-3.0, 3.0, 300), 2.0 + rng.uniform(0.0, spread, 300)], axis=1)
    expected = _brute_pairs(features, 0.1)
    assert _as_set(*neighbour_pairs(features, 0.1, "auto")) == expected
    np.testing.assert_array_equal(
        fast_dbscan_labels(features, 0.1, 3), _sklearn(features, 0.1, 3, "kd_tree")
    )
