# One loop nest per kernel is the point of compiling them (a call per stage is what numpy
# pays for): the branch and statement counts of a single function are expected here.
# ruff: noqa: PLR0912, PLR0915
"""The compiled loops of the numba localiser: exact DBSCAN and the per-cluster summaries.

Both are plain Python loops compiled by numba (``cache=True``: compiled once per machine,
then loaded from numba's cache in a fraction of a second). They compute, in one pass each,
what :mod:`lcfusion.core.clustering` computes with about 150 numpy calls; every value
is the same operation in the same float64 order as there, so the results agree bit for bit
(sums in numpy's pairwise order).

One concern, the compiled localisation kernels, so the module is longer than most.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit

from lcfusion.core.geometry import MIN_DEPTH_M
from lcfusion.core.neighbour_search import SLACK
from lcfusion.core.types import BoolArray, FloatArray, IntArray

__all__ = [
    "FEATURE_MODES",
    "PROJECTION_MODES",
    "dbscan_labels",
    "localise_translated",
    "summarise",
]

#: ``summarise``'s projection modes: no camera; an undistorted pinhole in the thesis or the
#: optical convention (projected here); pixels projected beforehand (a distorted camera).
PROJECTION_MODES = {"none": 0, "thesis": 1, "optical": 2, "given": 3}

#: Feature sets: thesis (Y_cam, r) in a thesis camera frame, in an optical one (−X_cam, r),
#: and laser-frame (x, y).
FEATURE_MODES = {"thesis-thesis": 0, "thesis-optical": 1, "xy": 2}


#: numpy's pairwise-summation block (``PW_BLOCKSIZE``).
_PAIRWISE_BLOCK = 128

#: Bucketing along feature 1 gives way to a full sort beyond this many buckets per point.
_MAX_BUCKETS_PER_POINT = 4

#: Longest run sorted by insertion (quadratic); longer ones go to ``np.sort`` first.
_INSERTION_SORT_MAX = 32

_Function = TypeVar("_Function", bound=Callable[..., Any])


def _compiled(function: _Function) -> _Function:
    """numba's ``njit`` (cached on disk, GIL released), typed as the Python function."""
    return cast(_Function, njit(cache=True, nogil=True, error_model="numpy")(function))


@_compiled
def _valid_points(
    ranges_m: FloatArray,
    bearings_rad: FloatArray,
    cos_bearing: FloatArray,
    sin_bearing: FloatArray,
    range_min_m: float,
    range_max_m: float,
    z_m: float,
    translation_m: FloatArray,
) -> tuple[FloatArray, FloatArray, IntArray, FloatArray, FloatArray]:
    """``geometry.scan_arrays`` plus a translation-only laser → camera transform.

    Returns (xyz_m, points_camera_m, beam_index, ranges_m, bearings_rad) of the beams with
    range_min ≤ r ≤ range_max (NaN fails both), the same operations as the numpy code.
    """
    n_valid = 0
    for b in range(ranges_m.size):
        r = ranges_m[b]
        if r >= range_min_m and r <= range_max_m:
            n_valid += 1
    xyz = np.empty((n_valid, 3))
    camera = np.empty((n_valid, 3))
    beams = np.empty(n_valid, np.int64)
    ranges = np.empty(n_valid)
    bearings = np.empty(n_valid)
    k = 0
    for b in range(ranges_m.size):
        r = ranges_m[b]
        if r >= range_min_m and r <= range_max_m:
            xyz[k, 0] = r * cos_bearing[b]
            xyz[k, 1] = r * sin_bearing[b]
            xyz[k, 2] = z_m
            for axis in range(3):
                camera[k, axis] = xyz[k, axis] + translation_m[axis]
            beams[k] = b
            ranges[k] = r
            bearings[k] = bearings_rad[b]
            k += 1
    return xyz, camera, beams, ranges, bearings


@_compiled
def _feature_pairs(
    xyz_m: FloatArray, points_camera_m: FloatArray, ranges_m: FloatArray, feature_mode: int
) -> FloatArray:
    """``clustering``'s (N, 2) features; ``feature_mode`` one of :data:`FEATURE_MODES`."""
    n = ranges_m.size
    features = np.empty((n, 2))
    for i in range(n):
        if feature_mode == 0:
            features[i, 0] = points_camera_m[i, 1]
            features[i, 1] = ranges_m[i]
        elif feature_mode == 1:
            features[i, 0] = -points_camera_m[i, 0]
            features[i, 1] = ranges_m[i]
        else:
            features[i, 0] = xyz_m[i, 0]
            features[i, 1] = xyz_m[i, 1]
    return features


@_compiled
def dbscan_labels(x: FloatArray, eps: float, min_samples: int) -> IntArray:
    """scikit-learn's DBSCAN labels of (N, 2) features (see ``fast_dbscan`` for the rules).

    Candidates: buckets (or a sweep) along feature 1, wider than eps by
    ``neighbour_search.sorted_reach``'s margin;
    neighbours: ``(Δx0)² + (Δx1)² ≤ eps²`` in scikit-learn's order. Core components by
    union-find whose root is the component's lowest index, so cluster k is the component with
    the k-th lowest core index; a border point joins the lowest-numbered cluster among its
    core neighbours — exactly what scikit-learn's depth-first expansion produces.
    """
    n = x.shape[0]
    labels = np.full(n, -1, np.int64)
    if n == 0:
        return labels
    low = x[0, 1]
    high = x[0, 1]
    for i in range(n):
        low = min(low, x[i, 1])
        high = max(high, x[i, 1])
    reach = eps + SLACK * (eps + max(abs(low), abs(high)))
    eps2 = eps * eps
    # Candidates of the point at position p of ``order``: positions p + 1 … window_end[p] − 1.
    # Points are ordered by buckets of feature 1 a little wider than ``reach`` (a counting
    # sort), so a neighbour lies in the same bucket or the next; with too many buckets for
    # the points, by a full sort and a sweep instead.
    width = reach * (1.0 + 1e-6)
    order = np.empty(n, np.int64)
    window_end = np.empty(n, np.int64)
    if (high - low) / width < _MAX_BUCKETS_PER_POINT * n:
        n_buckets = int((high - low) / width) + 1
        bucket = np.empty(n, np.int64)
        bucket_start = np.zeros(n_buckets + 2, np.int64)
        for i in range(n):
            b = int((x[i, 1] - low) / width)
            bucket[i] = b
            bucket_start[b + 1] += 1
        for b in range(n_buckets + 1):
            bucket_start[b + 1] += bucket_start[b]
        fill = bucket_start.copy()
        for i in range(n):
            position = fill[bucket[i]]
            order[position] = i
            window_end[position] = bucket_start[bucket[i] + 2]
            fill[bucket[i]] += 1
    else:
        order[:] = np.argsort(x[:, 1], kind="mergesort")
        q = 0
        for p in range(n):
            q = max(q, p + 1)
            limit = x[order[p], 1] + reach
            while q < n and x[order[q], 1] <= limit:
                q += 1
            window_end[p] = q
    s0 = np.empty(n)
    s1 = np.empty(n)
    n_candidates = 0
    for p in range(n):
        s0[p] = x[order[p], 0]
        s1[p] = x[order[p], 1]
        n_candidates += window_end[p] - p - 1
    # Neighbours of sorted position p: (order[p], second[k]) for k in pairs[p]:pairs[p + 1].
    second = np.empty(n_candidates, np.int64)
    pairs = np.empty(n + 1, np.int64)
    counts = np.ones(n, np.int64)  # the point itself counts
    m = 0
    for p in range(n):
        pairs[p] = m
        a0 = s0[p]
        a1 = s1[p]
        found = 0
        for q in range(p + 1, window_end[p]):
            d0 = s0[q] - a0
            d1 = s1[q] - a1
            # Branch-free: whether a candidate is a neighbour is unpredictable, so every
            # candidate is written and only neighbours advance m.
            near = d0 * d0 + d1 * d1 <= eps2
            j = order[q]
            second[m] = j
            counts[j] += near
            found += near
            m += near
        counts[order[p]] += found
    pairs[n] = m
    core = counts >= min_samples
    parent = np.arange(n)
    # Consecutive core points that are neighbours (most of a scan's links, in beam order)
    # hang straight under their run's first point: the finds below then take a hop or two.
    for i in range(1, n):
        if core[i] and core[i - 1]:
            d0 = x[i, 0] - x[i - 1, 0]
            d1 = x[i, 1] - x[i - 1, 1]
            if d0 * d0 + d1 * d1 <= eps2:
                parent[i] = parent[i - 1]
    for p in range(n):
        root_i = order[p]
        if not core[root_i]:
            continue
        while parent[root_i] != root_i:
            root_i = parent[root_i]
        for k in range(pairs[p], pairs[p + 1]):
            j = second[k]
            if not core[j]:
                continue
            while parent[j] != j:
                parent[j] = parent[parent[j]]
                j = parent[j]
            if root_i < j:
                parent[j] = root_i
            elif j < root_i:
                parent[root_i] = j
                root_i = j
    n_clusters = 0
    for i in range(n):
        # Every parent has a lower index (unions hang the higher root under the lower), so
        # in index order a core point's parent already points at its root.
        if core[i]:
            if parent[i] == i:
                labels[i] = n_clusters
                n_clusters += 1
            else:
                parent[i] = parent[parent[i]]
                labels[i] = labels[parent[i]]
    # Border points: the lowest-numbered cluster among their core neighbours.
    for p in range(n):
        i = order[p]
        if core[i]:
            for k in range(pairs[p], pairs[p + 1]):
                j = second[k]
                if not core[j] and (labels[j] < 0 or labels[i] < labels[j]):
                    labels[j] = labels[i]
        else:
            for k in range(pairs[p], pairs[p + 1]):
                j = second[k]
                if core[j] and (labels[i] < 0 or labels[j] < labels[i]):
                    labels[i] = labels[j]
    return labels


@_compiled
def _pairwise_sum(values: FloatArray, start: int, count: int, axis: int) -> float:
    """Sum of ``values[start:start + count, axis]`` in numpy's pairwise order.

    numpy's float64 ``add`` reduction: fewer than 8 values in a row; up to 128 in eight
    interleaved partial sums combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)),
    then the remainder; more, split in two at a multiple of 8. So a reduction's first value
    plus this sum of the rest is bit for bit ``np.add.reduceat``'s.
    """
    if count < 8:
        partial = -0.0
        for i in range(start, start + count):
            partial += values[i, axis]
        return partial
    if count <= _PAIRWISE_BLOCK:
        r0 = values[start, axis]
        r1 = values[start + 1, axis]
        r2 = values[start + 2, axis]
        r3 = values[start + 3, axis]
        r4 = values[start + 4, axis]
        r5 = values[start + 5, axis]
        r6 = values[start + 6, axis]
        r7 = values[start + 7, axis]
        i = start + 8
        end_of_blocks = start + count - count % 8
        while i < end_of_blocks:
            r0 += values[i, axis]
            r1 += values[i + 1, axis]
            r2 += values[i + 2, axis]
            r3 += values[i + 3, axis]
            r4 += values[i + 4, axis]
            r5 += values[i + 5, axis]
            r6 += values[i + 6, axis]
            r7 += values[i + 7, axis]
            i += 8
        total: float = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < start + count:
            total += values[i, axis]
            i += 1
        return total
    half = count // 2
    half -= half % 8
    low: float = _pairwise_sum(values, start, half, axis)
    high: float = _pairwise_sum(values, start + half, count - half, axis)
    return low + high


@_compiled
def _median(values: FloatArray, count: int) -> float:
    """``np.median`` of ``values[:count]`` (count ≥ 1), sorting them in place.

    The mean (a + b) / 2 of the two middle values (one value twice for an odd count), as
    numpy computes it. Insertion sort for the tens of points of a typical cluster.
    """
    if count > _INSERTION_SORT_MAX:
        values[:count] = np.sort(values[:count])
    for i in range(1, count):
        value = values[i]
        j = i - 1
        while j >= 0 and values[j] > value:
            values[j + 1] = values[j]
            j -= 1
        values[j + 1] = value
    low: float = values[(count - 1) // 2]
    high: float = values[count // 2]
    return (low + high) / 2


@_compiled
def summarise(
    labels: IntArray,
    xyz_m: FloatArray,
    points_camera_m: FloatArray,
    beam_index: IntArray,
    ranges_m: FloatArray,
    bearings_rad: FloatArray,
    mode: int,
    intrinsics: FloatArray,
    uv_px: FloatArray,
    depth_m: FloatArray,
    in_front: BoolArray,
    in_image: BoolArray,
    bearing_order: int,
) -> tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray, IntArray]:
    """Per cluster of ``labels`` (−1 = noise): the statistics of ``core.clustering``.

    ``intrinsics`` is (fx, fy, cx, cy, W, H); ``mode`` one of :data:`PROJECTION_MODES`; in
    mode 3 (``given``) ``uv_px``, ``depth_m``, ``in_front`` and ``in_image`` are the points'
    projection, otherwise they are ignored. ``bearing_order`` is +1 / −1 when the bearings
    increase / decrease along the points, 0 when neither. Projection in modes 1–2 is
    ``geometry.project_undistorted``'s arithmetic, operation for operation. Returns the
    fields of ``core.clustering.ClusterTable`` (stats in its ``STAT_COLUMNS``).
    """
    n = labels.size
    n_labels = 0
    for i in range(n):
        n_labels = max(n_labels, labels[i] + 1)
    per_label = np.zeros(n_labels, np.int64)
    for i in range(n):
        if labels[i] >= 0:
            per_label[labels[i]] += 1
    dense = np.full(n_labels, -1, np.int64)
    k = 0
    for label in range(n_labels):
        if per_label[label] > 0:
            dense[label] = k
            k += 1
    bounds = np.zeros((k, 2), np.int64)
    members = 0
    for label in range(n_labels):
        if dense[label] >= 0:
            bounds[dense[label], 0] = members
            members += per_label[label]
            bounds[dense[label], 1] = members
    fill = bounds[:, 0].copy()
    grouped = np.empty(members, np.int64)
    for i in range(n):  # a counting sort: stable, each cluster's points in point order
        if labels[i] >= 0:
            c = dense[labels[i]]
            grouped[fill[c]] = i
            fill[c] += 1
    xyz = np.empty((members, 3))
    camera = np.empty((members, 3))
    beams = np.empty(members, np.int64)
    for position in range(members):
        i = grouped[position]
        for axis in range(3):
            xyz[position, axis] = xyz_m[i, axis]
            camera[position, axis] = points_camera_m[i, axis]
        beams[position] = beam_index[i]

    fx = intrinsics[0]
    fy = intrinsics[1]
    cx = intrinsics[2]
    cy = intrinsics[3]
    width_px = intrinsics[4]
    height_px = intrinsics[5]
    shift_u = width_px - 2.0 * cx
    shift_v = height_px - 2.0 * cy
    centroids = np.zeros((k, 3))
    stats = np.zeros((k, 10))
    rows = np.empty(members)
    depths = np.empty(members)
    for c in range(k):
        s = bounds[c, 0]
        e = bounds[c, 1]
        nearest = ranges_m[grouped[s]]
        u_min = np.inf
        u_max = -np.inf
        first = s
        last = s
        n_front = 0
        n_inside = 0
        for position in range(s, e):
            i = grouped[position]
            nearest = min(nearest, ranges_m[i])
            if bearing_order == 0:
                if bearings_rad[i] < bearings_rad[grouped[first]]:
                    first = position
                if bearings_rad[i] > bearings_rad[grouped[last]]:
                    last = position
            if mode == 0:
                continue
            if mode == 3:
                depth = depth_m[i]
                front = in_front[i]
                u = uv_px[i, 0]
                v = uv_px[i, 1]
                inside = in_image[i]
            else:
                if mode == 1:
                    depth = camera[position, 0]
                    lateral_u = -camera[position, 1]
                    lateral_v = -camera[position, 2]
                else:
                    depth = camera[position, 2]
                    lateral_u = camera[position, 0]
                    lateral_v = camera[position, 1]
                front = depth > MIN_DEPTH_M
                inverse_z = 1.0 / max(depth, MIN_DEPTH_M)
                u = lateral_u * inverse_z * fx + cx
                v = lateral_v * inverse_z * fy + cy
                if mode == 1:
                    u += shift_u
                    v += shift_v
                inside = (
                    front and u >= -0.5 and u < width_px - 0.5 and v >= -0.5 and v < height_px - 0.5
                )
            if front:
                depths[n_front] = depth
                n_front += 1
            if inside:
                u_min = min(u_min, u)
                u_max = max(u_max, u)
                rows[n_inside] = v
                n_inside += 1
        for axis in range(3):
            # The first value, then the rest summed pairwise: np.add.reduceat's order.
            total = xyz[s, axis] + _pairwise_sum(xyz, s + 1, e - s - 1, axis)
            centroids[c, axis] = total / (e - s)
        # With monotonic bearings the extremes are the ends (ties then go to the ends too,
        # as core's slicing does); otherwise the first argmin and argmax.
        if bearing_order > 0:
            first, last = s, e - 1
        elif bearing_order < 0:
            first, last = e - 1, s
        dx = xyz[last, 0] - xyz[first, 0]
        dy = xyz[last, 1] - xyz[first, 1]
        stats[c, 0] = nearest
        stats[c, 1] = bearings_rad[grouped[first]]
        stats[c, 2] = bearings_rad[grouped[last]]
        stats[c, 3] = np.sqrt(dx * dx + dy * dy)
        if n_inside:
            stats[c, 4] = u_min
            stats[c, 5] = u_max
            stats[c, 6] = _median(rows, n_inside)
            stats[c, 8] = 1.0
        if n_front:
            stats[c, 7] = _median(depths, n_front)
            stats[c, 9] = 1.0
    # Output order: nearest first, ties by the first bearing, then by label (stable
    # insertion sort: a scan has tens of clusters).
    order = np.arange(k)
    for position in range(1, k):
        c = order[position]
        j = position - 1
        while j >= 0 and (
            stats[order[j], 0] > stats[c, 0]
            or (stats[order[j], 0] == stats[c, 0] and stats[order[j], 1] > stats[c, 1])
        ):
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = c
    return xyz, camera, beams, bounds, centroids, stats, order


@_compiled
def localise_translated(
    ranges_m: FloatArray,
    bearings_rad: FloatArray,
    cos_bearing: FloatArray,
    sin_bearing: FloatArray,
    range_min_m: float,
    range_max_m: float,
    z_m: float,
    translation_m: FloatArray,
    feature_mode: int,
    eps: float,
    min_samples: int,
    mode: int,
    intrinsics: FloatArray,
    bearing_order: int,
) -> tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray, IntArray]:
    """Scan → clusters in one call: valid points, features, DBSCAN, summaries.

    The extrinsic is a translation only, the camera absent or undistorted (``mode`` 0–2).
    """
    xyz, camera, beams, ranges, bearings = _valid_points(
        ranges_m,
        bearings_rad,
        cos_bearing,
        sin_bearing,
        range_min_m,
        range_max_m,
        z_m,
        translation_m,
    )
    features = _feature_pairs(xyz, camera, ranges, feature_mode)
    labels = dbscan_labels(features, eps, min_samples)
    nothing = np.empty(0)
    return summarise(
        labels,
        xyz,
        camera,
        beams,
        ranges,
        bearings,
        mode,
        intrinsics,
        np.empty((0, 2)),
        nothing,
        np.empty(0, np.bool_),
        np.empty(0, np.bool_),
        bearing_order,
    )
