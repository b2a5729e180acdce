"""Exact DBSCAN shortcut for points in scan (beam) order: most of the work along the beam axis.

:func:`scan_order_labels` returns scikit-learn's DBSCAN labels for (N, 2) features whose rows
are in scan order, or ``None`` when its certificate fails and the general method
(:func:`lcfusion.core.fast_dbscan.fast_dbscan_labels`) must decide. It never returns a
different answer: every shortcut below is a proof, not a heuristic.

With m = min_samples − 1 (neighbours besides the point itself needed for a core point):

1. **Certain core points.** The exact neighbour test (see :mod:`.fast_dbscan`) is applied to
   the pairs (i, i + k), k = 1 … m, only: a point with at least m neighbours among those is a
   core point whatever else lies around it. On a scan that is almost every point of an object.
2. **The rest (run ends, isolated returns)** get their complete neighbourhoods from a sweep
   over the points sorted by the second feature (the range, for the thesis features), with
   the float margins of :mod:`.fast_dbscan`. That settles their core status and, for the
   non-core ones, the border assignment (lowest cluster number among core neighbours).
3. **Connectivity.** Consecutive core points (in scan order) within eps form chains; a chain
   is connected. Two chains can only belong to one cluster through a core–core pair within
   eps, which needs their bounding boxes to come within eps on both axes. Pairs of chains
   that do are checked point against point (at most :data:`MAX_CHAIN_CHECKS` of them, else
   ``None``); chains that are joined are merged with a union–find.

Clusters are numbered by their lowest-index core point, as scikit-learn's index-ordered
expansion numbers them: chains are numbered in scan order, so a cluster's first chain holds
its lowest core point.
"""

from __future__ import annotations

import numpy as np

from lcfusion.core.neighbour_search import (
    SLACK,
    ComplexArray,
    complex_squared,
    expand_ranges,
    sorted_reach,
)
from lcfusion.core.types import BoolArray, FloatArray, IntArray

__all__ = ["MAX_CHAIN_CHECKS", "scan_order_labels"]

#: Chain pairs with overlapping eps-boxes checked point against point before giving up.
MAX_CHAIN_CHECKS = 8
#: Largest min_samples − 1 for which step 1 is tried (it costs one pass per offset).
_MAX_OFFSET = 4
_ZERO = np.zeros(1, dtype=np.intp)


def scan_order_labels(x: FloatArray, eps: float, min_samples: int) -> IntArray | None:
    """DBSCAN labels of contiguous (N, 2) float64 features in scan order, or ``None``.

    ``None`` means "not certified here": too few points, a min_samples outside 2 … 5, or more
    than :data:`MAX_CHAIN_CHECKS` pairs of chains that could touch. Inputs are assumed valid
    (finite, eps > 0), as :func:`~lcfusion.core.fast_dbscan.fast_dbscan_labels` checks them.
    """
    n = x.shape[0]
    m = min_samples - 1
    if not 1 <= m <= _MAX_OFFSET or n <= 2 * m or x.shape[1] != 2:
        return None
    z = x.view(np.complex128).reshape(n)
    eps2 = eps * eps
    count = np.zeros(n, dtype=np.intp)
    for k in range(1, m + 1):
        near = complex_squared(z[k:] - z[:-k]) <= eps2
        count[k:] += near
        count[:-k] += near
    core = count >= m
    unsure = (~core).nonzero()[0]
    if unsure.size:
        owner, candidate, within, groups = _neighbourhoods(x, z, unsure, eps)
        core[unsure] = np.add.reduceat(within, groups, dtype=np.intp) >= min_samples
    labels = np.empty(n, dtype=np.int64)
    labels.fill(-1)
    members = core.nonzero()[0]
    if members.size == 0:
        return labels
    chained = z.take(members)
    breaks = (complex_squared(chained[1:] - chained[:-1]) > eps2).nonzero()[0] + 1
    starts = np.concatenate((_ZERO, breaks))
    stops = np.concatenate((breaks, (members.size,)))
    cluster_of_chain = _join_chains(chained, starts, stops, eps, x)
    if cluster_of_chain is None:
        return None
    labels[members] = cluster_of_chain.repeat(stops - starts)
    if unsure.size:
        border = within & core.take(candidate)
        border &= ~core.take(owner)
        points = owner[border]
        if points.size:
            best = np.empty(n, dtype=np.int64)
            best.fill(n)
            np.minimum.at(best, points, labels.take(candidate[border]))
            labels[points] = best[points]
    return labels


def _neighbourhoods(
    x: FloatArray, z: ComplexArray, queries: IntArray, eps: float
) -> tuple[IntArray, IntArray, BoolArray, IntArray]:
    """Every (query, candidate) pair within eps on axis 1, whether it is a neighbour, and
    where each query's entries start.

    Candidates come from windows of width eps (plus a float margin that keeps them a
    superset) in the points sorted by axis 1; the query itself is always among them, so each
    query owns at least one entry and the entries are grouped by query, in query order.
    """
    r = x[:, 1]
    order = r.argsort()
    ordered = r.take(order)
    reach = sorted_reach(ordered, eps)
    values = r.take(queries)
    lo = ordered.searchsorted(values - reach, "left")
    hi = ordered.searchsorted(values + reach, "right")
    owner, positions, begin = expand_ranges(lo, hi, queries)
    candidate = order.take(positions)
    within = complex_squared(z.take(candidate) - z.take(owner)) <= eps * eps
    return owner, candidate, within, begin


def _join_chains(
    chained: ComplexArray, starts: IntArray, stops: IntArray, eps: float, x: FloatArray
) -> IntArray | None:
    """Cluster number of every chain (chains in scan order), or ``None`` past the check limit.

    ``chained`` holds the core points (complex features) in scan order, chain ``c`` being
    ``chained[starts[c]:stops[c]]``; ``x`` are all the features (for the float margin).
    """
    n_chains = starts.size
    if n_chains == 1:
        return _ZERO
    points = chained.view(np.float64).reshape(-1, 2)
    low = np.minimum.reduceat(points, starts, axis=0)
    high = np.maximum.reduceat(points, starts, axis=0)
    # Rounding of the box differences stays far inside this margin (8 ulp of the magnitudes).
    reach = eps + 8.0 * SLACK * (eps + float(np.maximum.reduce(np.abs(x), axis=None)))
    gap0 = low[:, 0, None] - high[:, 0]
    gap1 = low[:, 1, None] - high[:, 1]
    close = (gap0 <= reach) & (gap0.transpose() <= reach)
    close &= (gap1 <= reach) & (gap1.transpose() <= reach)
    first, second = close.nonzero()
    # Every box is close to itself: the diagonal accounts for n_chains of the hits.
    if first.size == n_chains:
        return np.arange(n_chains)
    if (first.size - n_chains) // 2 > MAX_CHAIN_CHECKS:
        return None
    upper = first < second
    parent = list(range(n_chains))

    def root(chain: int) -> int:
        while parent[chain] != chain:
            parent[chain] = parent[parent[chain]]
            chain = parent[chain]
        return chain

    begin, end = starts.tolist(), stops.tolist()
    eps2 = eps * eps
    for a, b in zip(first[upper].tolist(), second[upper].tolist(), strict=True):
        root_a, root_b = root(a), root(b)
        if root_a == root_b:
            continue
        block = chained[begin[a] : end[a], None] - chained[begin[b] : end[b]]
        if np.count_nonzero(complex_squared(block) <= eps2):
            parent[max(root_a, root_b)] = min(root_a, root_b)
    roots = np.array([root(chain) for chain in range(n_chains)], dtype=np.intp)
    # A cluster's number: how many clusters have a lower first chain.
    numbering: IntArray = (roots == np.arange(n_chains)).cumsum() - 1
    return numbering.take(roots)
