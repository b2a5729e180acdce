"""Localisation: DBSCAN on scan features, cluster summaries, selection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from tests.core.scenes import CAMERA, LASER_TO_OPTICAL, wall_segment_scan

from lcfusion.core.clustering import (
    ClusteringConfig,
    dbscan_labels,
    localise,
    select_clusters,
)
from lcfusion.core.types import Extrinsic
from lcfusion.errors import ClusteringError


def test_two_objects_become_two_clusters_nearest_first() -> None:
    scan = wall_segment_scan([(4.0, 20.0, 26.0), (2.0, -5.0, 5.0)])
    clusters = localise(scan, LASER_TO_OPTICAL, CAMERA)
    assert [c.label for c in clusters] == [0, 1]
    near, far = clusters
    assert near.nearest_m == pytest.approx(2.0)
    assert near.n_points == 21
    assert near.bearing_min_rad == pytest.approx(math.radians(-5))
    assert near.bearing_max_rad == pytest.approx(math.radians(5))
    assert near.width_m == pytest.approx(2 * 2.0 * math.tan(math.radians(5)))
    np.testing.assert_allclose(near.centroid_laser_m[:2], [2.0, 0.0], atol=1e-3)
    assert far.nearest_m == pytest.approx(4.0 / math.cos(math.radians(20)))
    assert far.bearing_rad == pytest.approx(math.radians(23), abs=math.radians(0.3))


def test_cluster_pixel_span_matches_the_projected_extremes() -> None:
    scan = wall_segment_scan([(2.0, -5.0, 5.0)])
    (cluster,) = localise(scan, LASER_TO_OPTICAL, CAMERA)
    half = 500.0 * math.tan(math.radians(5))
    assert cluster.pixel_span_u == pytest.approx((320 - half, 320 + half))
    assert cluster.pixel_v == pytest.approx(240 + 500 * 0.5 / 2.0)
    assert cluster.depth_m == pytest.approx(2.0)


def test_isolated_returns_are_noise() -> None:
    scan = wall_segment_scan([(2.0, -5.0, 5.0), (6.0, 40.0, 40.0), (7.0, -60.0, -59.5)])
    clusters = localise(scan, LASER_TO_OPTICAL, CAMERA, ClusteringConfig(min_samples=3))
    assert len(clusters) == 1


def test_thesis_features_separate_a_post_from_the_wall_it_occludes() -> None:
    # A near post in front of a far wall: r separates the post from the wall, and the gap in
    # Y_cam that the post's shadow leaves splits the wall into a left and a right part.
    scan = wall_segment_scan([(1.5, -2.0, 2.0), (3.0, -15.0, 15.0)])
    clusters = localise(scan, LASER_TO_OPTICAL, CAMERA, ClusteringConfig(features="thesis"))
    assert [c.n_points for c in clusters] == [9, 26, 26]
    wall_edge = 3.0 / math.cos(math.radians(2.5))
    assert [c.nearest_m for c in clusters] == pytest.approx([1.5, wall_edge, wall_edge])
    assert clusters[1].bearing_max_rad < 0.0 < clusters[2].bearing_min_rad


def test_xy_features_use_euclidean_distance_in_the_scan_plane() -> None:
    scan = wall_segment_scan([(2.0, -5.0, 5.0)])
    clusters = localise(scan, None, None, ClusteringConfig(features="xy", eps_m=0.05))
    assert len(clusters) == 1
    assert clusters[0].pixel_span_u is None


def test_out_of_view_cluster_has_no_pixel_span_and_is_not_selected() -> None:
    scan = wall_segment_scan([(0.25, 70.0, 80.0), (3.0, -3.0, 3.0)])
    clusters = localise(scan, LASER_TO_OPTICAL, CAMERA)
    assert clusters[0].pixel_span_u is None
    (chosen,) = select_clusters(clusters, "closest")
    assert chosen.nearest_m == pytest.approx(3.0)
    assert len(select_clusters(clusters, "all")) == 1
    assert len(select_clusters(clusters, "all", require_in_view=False)) == 2


def test_localise_works_in_the_thesis_convention() -> None:
    scan = wall_segment_scan([(2.0, -5.0, 5.0)])
    (cluster,) = localise(scan, Extrinsic.thesis(), CAMERA)
    half = 500.0 * math.tan(math.radians(5))
    # Thesis: px = W − (Y·fx/X + cx) with Y_cam = Y_laser + 0.015.
    shift = 500.0 * 0.015 / 2.0
    assert cluster.pixel_span_u == pytest.approx((320 - half - shift, 320 + half - shift), abs=1e-6)


@pytest.mark.parametrize(
    ("eps", "min_samples", "message"),
    [(0.0, 3, "eps must be positive"), (0.1, 0, "min_samples must be at least 1")],
)
def test_invalid_dbscan_parameters_raise(eps: float, min_samples: int, message: str) -> None:
    with pytest.raises(ClusteringError, match=message):
        dbscan_labels(np.zeros((3, 2)), eps, min_samples)


def test_non_finite_features_raise() -> None:
    with pytest.raises(ClusteringError, match="NaN or inf"):
        dbscan_labels(np.array([[0.0, np.nan]]), 0.1, 1)


def test_empty_scan_gives_no_clusters() -> None:
    scan = wall_segment_scan([])
    assert localise(scan, LASER_TO_OPTICAL, CAMERA) == []


def _core_mask(x: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    counts: np.ndarray = (d <= eps).sum(axis=1) >= min_samples
    return counts


@settings(max_examples=150, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 60), st.just(2)), elements=st.floats(-2, 2)),
    st.randoms(use_true_random=False),
)
def test_cluster_labels_are_invariant_to_point_order(points: np.ndarray, rnd: object) -> None:
    eps, min_samples = 0.3, 3
    order = np.arange(points.shape[0])
    rnd.shuffle(order)  # type: ignore[attr-defined]
    labels = dbscan_labels(points, eps, min_samples)
    shuffled = np.empty_like(labels)
    shuffled[order] = dbscan_labels(points[order], eps, min_samples)
    core = _core_mask(points, eps, min_samples)
    # Core points: the same partition up to renaming. Border points may go to either
    # neighbouring cluster (DBSCAN's known order dependence) but are never noise in one
    # order and clustered in the other.
    pairs = {(a, b) for a, b in zip(labels[core], shuffled[core], strict=True)}
    assert len(pairs) == len({a for a, _ in pairs}) == len({b for _, b in pairs})
    np.testing.assert_array_equal(labels == -1, shuffled == -1)
