"""Fast exact DBSCAN for the small point sets of one laser scan, and a breakpoint segmenter.

:func:`fast_dbscan_labels` returns **the same labels** as scikit-learn's
``DBSCAN(eps, min_samples).fit_predict(features)`` — not only the same partition: the same
core points, the same cluster numbers and the same border-point assignment — in pure numpy,
about 15–20× faster for a 361-beam scan (``docs/performance.md``).

For (N, 2) features and min_samples 2 … 5 it first tries the scan-order shortcut of
:mod:`lcfusion.core.scan_order_dbscan` (most work along the beam order, about 1.5× faster
again on a 361-beam scan), which either returns the same labels or declines; the general
method below decides what it declines (about a fifth of the real scans of the shared data).

Neighbourhoods use the distance scikit-learn's kd-tree and ball-tree compare:
``(x_i0 − x_j0)² + (x_i1 − x_j1)² + … ≤ eps²`` in float64, the point itself included. Candidate
pairs come from a sort-and-sweep along axis 1 (for the thesis features, the range: a scan's
few hundred points make a few thousand candidates) when it proposes at most 16 candidates
per point, else from a uniform grid of ``eps``-sized cells over the first two feature axes
(points sorted by cell; ``searchsorted`` gives every point's candidate ranges); for
one-dimensional features from a sweep along axis 0. Both only *propose* candidates, with
margins that provably cover float rounding; membership is decided by the exact test above.

Labels follow scikit-learn's ``dbscan_inner``, which expands clusters depth-first from core
points in index order: cluster ``k`` is the one whose lowest-index core point is the
``k``-th lowest, and a border point (non-core, within ``eps`` of a core point) goes to the
first cluster that reaches it, i.e. the lowest-numbered cluster among its core neighbours.
Connected components of the core points are found by collapsing runs of consecutive core
points that are neighbours (a scan's clusters are mostly such runs, in beam order) and
joining the runs by min-label propagation with pointer jumping.

Known difference (documented, tested): scikit-learn's own decisions are not consistent at the
last bit. Its trees accept whole nodes when the *square-rooted* bound is ≤ eps, and its brute
path (taken under ``algorithm="auto"`` for fewer than 12 points) uses ``‖a‖² − 2a·b + ‖b‖²``.
A pair whose squared distance lies within rounding error of eps² can therefore be a neighbour
for scikit-learn and not here, or the reverse. Exact ties (e.g. points exactly ``eps`` apart
along an axis, or on a dyadic grid) agree.

:func:`breakpoint_labels` is *not* DBSCAN: classic scan-order breakpoint segmentation.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

import numpy as np

from lcfusion.core.neighbour_search import complex_squared, expand_ranges, sorted_reach
from lcfusion.core.scan_order_dbscan import scan_order_labels
from lcfusion.core.types import BoolArray, FloatArray, IntArray
from lcfusion.errors import ClusteringError

__all__ = ["breakpoint_labels", "checked_features", "fast_dbscan_labels", "neighbour_pairs"]


def checked_features(features: FloatArray, eps: float) -> FloatArray:
    """Features as C-contiguous float64 (N, D) after checking them and ``eps``.

    Raises:
        ClusteringError: for eps ≤ 0 or non-finite, D = 0 or not 2-D, non-finite features.
    """
    if not eps > 0.0 or not np.isfinite(eps):
        raise ClusteringError(f"eps must be positive and finite, got {eps}")
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] == 0:
        raise ClusteringError(f"features must be (N, D) with D >= 1, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ClusteringError("features contain NaN or inf; drop invalid beams first")
    return np.ascontiguousarray(x)


def _squared_distances(x: FloatArray, i: IntArray, j: IntArray) -> FloatArray:
    # Summed dimension by dimension in index order, as scikit-learn's rdist does, so that
    # fl(d²) is bit-for-bit the value its kd-tree compares with eps².
    if x.shape[1] == 2:
        z = x.view(np.complex128).reshape(-1)
        return complex_squared(z[j] - z[i])
    d2 = np.zeros(i.size)
    for k in range(x.shape[1]):
        dk = x[j, k] - x[i, k]
        d2 += dk * dk
    return d2


def _sweep_windows(values: FloatArray, eps: float) -> tuple[IntArray, IntArray, IntArray]:
    """Sort ``values``; the order and, per sorted position p, the window [lo, hi) of q > p
    (with the float margin of :func:`~.neighbour_search.sorted_reach`)."""
    order = values.argsort(kind="stable")
    ordered = values[order]
    hi = ordered.searchsorted(ordered + sorted_reach(ordered, eps), side="right")
    return order, _positions(values.size)[1:], hi


def _sweep_candidates(
    x: FloatArray, eps: float, axis: int = 0
) -> tuple[IntArray, IntArray, IntArray]:
    """Sort along ``axis``; candidate pairs (p, q), p < q sorted positions, and the order."""
    order, lo, hi = _sweep_windows(x[:, axis], eps)
    first, second, _ = expand_ranges(lo, hi, lo - 1)
    return order, first, second


@lru_cache(maxsize=16)
def _positions(n: int) -> IntArray:
    """0, 1, …, n (read-only, cached per n)."""
    positions = np.arange(n + 1, dtype=np.int64)
    positions.setflags(write=False)
    return positions


def _grid_candidates(x: FloatArray, eps: float) -> tuple[IntArray, IntArray, IntArray]:
    """Cells of side ~eps over axes 0 and 1; candidate pairs (p, q) of sorted positions.

    Cells are ``eps·(1 + 1e-6)`` wide (wider if more than 2³⁰ cells per axis would be
    needed), so that ⌊(v − v_min) / cell⌋ of two neighbours differ by at most one despite
    rounding. Points are sorted by cell; each looks at the rest of its own cell column
    (rows r−1…r+1, later in the order: one contiguous key range) and at rows r−1…r+1 of the
    next column (another one).
    """
    u, w = x[:, 0], x[:, 1]
    u0, w0 = float(u.min()), float(w.min())
    span = max(float(u.max()) - u0, float(w.max()) - w0)
    cell = max(eps * (1.0 + 1e-6), span / 2.0**30)
    row = ((w - w0) / cell).astype(np.int64)
    height = int(row.max()) + 2  # rows −1 and max + 1 never exist: no wrap-around
    key = ((u - u0) / cell).astype(np.int64) * height + row
    order = np.argsort(key, kind="stable")
    ordered = key[order]
    hi = np.searchsorted(ordered, np.concatenate([ordered + 1, ordered + (height + 1)]), "right")
    next_lo = np.searchsorted(ordered, ordered + (height - 1), side="left")
    position = np.arange(1, key.size + 1, dtype=np.int64)
    first, second, _ = expand_ranges(
        np.concatenate([position, next_lo]), hi, np.concatenate([position, position]) - 1
    )
    return order, first, second


def neighbour_pairs(
    features: FloatArray, eps: float, method: Literal["auto", "sweep", "grid"] = "auto"
) -> tuple[IntArray, IntArray]:
    """Every unordered pair of distinct points within ``eps`` (the DBSCAN neighbour relation).

    Args:
        features: (N, D) float64 features (units of ``eps``).
        eps: neighbourhood radius, > 0.
        method: ``"grid"`` (eps-sized cells over axes 0 and 1), ``"sweep"`` (sort along
            axis 0 and search a window of eps: fast when points spread along axis 0, quadratic
            when they line up across it), or ``"auto"`` (for D ≥ 2 a sweep along axis 1 when
            it proposes at most 16 candidates per point, else the grid; the sweep for D = 1).
            All give the same pairs.

    Returns:
        (i, j) int64 arrays of original indices with i ≠ j; each pair appears once, in no
        particular orientation.

    Raises:
        ClusteringError: for eps ≤ 0, a shape other than (N, D) or non-finite features.
    """
    return _pairs(checked_features(features, eps), eps, method)


#: "auto" sweeps along axis 1 (a scan's range, for the thesis features) when that proposes
#: at most this many candidates per point; otherwise (e.g. a room at constant range) the grid.
_SWEEP_CANDIDATES_PER_POINT = 16


def _pairs(x: FloatArray, eps: float, method: str) -> tuple[IntArray, IntArray]:
    n = x.shape[0]
    if n < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    if method == "sweep" or x.shape[1] == 1:
        order, first, second = _sweep_candidates(x, eps)
    elif method == "grid":
        order, first, second = _grid_candidates(x, eps)
    else:
        order, lo, hi = _sweep_windows(x[:, 1], eps)
        if int((hi - lo).sum()) <= _SWEEP_CANDIDATES_PER_POINT * n:
            first, second, _ = expand_ranges(lo, hi, lo - 1)
        else:
            order, first, second = _grid_candidates(x, eps)
    # Distances in sorted order (contiguous gathers); only the kept pairs are mapped back.
    ordered = x.take(order, axis=0)
    keep = (_squared_distances(ordered, first, second) <= eps * eps).nonzero()[0]
    return order[first[keep]], order[second[keep]]


def _components(core: BoolArray, i: IntArray, j: IntArray) -> IntArray:
    """Component number of every core point, in core-point order, numbered by lowest member.

    ``(i, j)`` are the core–core edges (original indices). Consecutive core points (in index
    order) joined by an edge form a run; runs are then merged along the remaining edges by
    min-label propagation with pointer jumping (a label only ever points to a lower run of
    the same component, so the fixed point is each component's lowest run).
    """
    rank = core.cumsum() - 1  # position of each core point among the core points
    ri, rj = rank[i], rank[j]
    step = ri - rj
    chained = np.zeros(int(rank[-1]) + 1, dtype=np.bool_)
    chained[ri[step == 1]] = True
    chained[rj[step == -1]] = True
    run = (~chained).cumsum() - 1  # run number of each core point
    ra, rb = run[ri], run[rj]
    across = (ra != rb).nonzero()[0]
    if across.size == 0:
        return run
    ra, rb = ra[across], rb[across]
    root: IntArray = np.arange(int(run[-1]) + 1, dtype=np.int64)
    while True:
        lowest = np.minimum(root[ra], root[rb])
        merged = root.copy()
        np.minimum.at(merged, ra, lowest)
        np.minimum.at(merged, rb, lowest)
        merged = merged[merged]
        if np.array_equal(merged, root):
            break
        root = merged
    component: IntArray = (np.cumsum(root == np.arange(root.size)) - 1)[root][run]
    return component


def fast_dbscan_labels(features: FloatArray, eps: float, min_samples: int) -> IntArray:
    """DBSCAN labels identical to scikit-learn's for (N, D) features; −1 marks noise.

    See the module docstring for the neighbour test, the label order and the one documented
    difference (float ties within rounding of eps²).

    Raises:
        ClusteringError: for eps ≤ 0, min_samples < 1, a shape other than (N, D) or
            non-finite features.
    """
    if min_samples < 1:
        raise ClusteringError(f"min_samples must be at least 1, got {min_samples}")
    x = checked_features(features, eps)
    shortcut = scan_order_labels(x, eps, min_samples)
    if shortcut is not None:
        return shortcut
    n = x.shape[0]
    labels = np.empty(n, dtype=np.int64)
    labels.fill(-1)
    i, j = _pairs(x, eps, "auto")
    # A point's neighbourhood counts itself, as scikit-learn's does.
    core = np.bincount(i, minlength=n) + np.bincount(j, minlength=n) >= min_samples - 1
    if not core.any():
        return labels
    core_i, core_j = core[i], core[j]
    both = core_i & core_j
    labels[core] = _components(core, i[both], j[both])
    one = (core_i != core_j).nonzero()[0]
    if one.size:
        # Border points: the lowest cluster number among their core neighbours, which is the
        # first cluster scikit-learn's index-ordered expansion reaches them from.
        bi, bj, from_i = i[one], j[one], core_i[one]
        border = np.where(from_i, bj, bi)
        best = np.empty(n, dtype=np.int64)
        best.fill(n)
        np.minimum.at(best, border, labels[np.where(from_i, bi, bj)])
        reached = best < n
        labels[reached] = best[reached]
    return labels


def breakpoint_labels(features: FloatArray, max_gap: float, min_points: int) -> IntArray:
    """Scan-order breakpoint segmentation (not DBSCAN); −1 marks points in short segments.

    Points are taken in their given order (a scan's beam order). A new segment starts wherever
    the feature-space distance between consecutive points exceeds ``max_gap``; segments with
    fewer than ``min_points`` points become noise. Segments are numbered 0, 1, … in scan order.
    Unlike DBSCAN, an object interrupted by one stray return splits in two, and two objects
    far apart in beam order never merge. A 360° scan is not wrapped around.

    Raises:
        ClusteringError: for max_gap ≤ 0, min_points < 1, a shape other than (N, D) or
            non-finite features.
    """
    if min_points < 1:
        raise ClusteringError(f"min_points must be at least 1, got {min_points}")
    x = checked_features(features, max_gap)
    n = x.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    step = np.diff(x, axis=0)
    gap = np.einsum("ij,ij->i", step, step) > max_gap * max_gap
    segment = np.concatenate([[0], np.cumsum(gap)])
    sizes = np.bincount(segment)
    kept = sizes >= min_points
    renumber = np.where(kept, np.cumsum(kept) - 1, -1)
    labels: IntArray = renumber[segment]
    return labels
