"""What the exact DBSCAN neighbour searches share (fast_dbscan, scan_order_dbscan).

Both decide neighbours by scikit-learn's test, ``(Δx0)² + (Δx1)² ≤ eps²`` summed in that
order in float64, and both propose candidates from windows of sorted values whose float
margin keeps them a superset of the true neighbours.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lcfusion.core.types import FloatArray, IntArray

__all__ = ["SLACK", "ComplexArray", "complex_squared", "expand_ranges", "sorted_reach"]

#: Relative slack that keeps the candidate windows a superset under float rounding
#: (8 units in the last place of the largest magnitude involved, see :func:`sorted_reach`).
SLACK = 1e-15

#: Two features as one complex number (x0 + i·x1): one subtraction per pair of points.
ComplexArray = NDArray[np.complex128]


def complex_squared(dz: ComplexArray) -> FloatArray:
    """(Δx0)² + (Δx1)² of complex-packed differences, summed in scikit-learn's order.

    So ``fl(d²)`` is bit for bit the value scikit-learn's kd-tree compares with eps².
    """
    real = dz.real
    imag = dz.imag
    d2: FloatArray = real * real
    d2 += imag * imag
    return d2


def sorted_reach(ordered: FloatArray, eps: float) -> float:
    """How far from a value to search ``ordered`` (sorted, not empty) for its neighbours.

    A neighbour has fl((v_q − v_p)²) ≤ fl(eps²), hence |v_q − v_p| ≤ eps(1 + u)² in exact
    arithmetic (u = 2⁻⁵³); searching to v_p ± (eps + slack) with slack = 1e-15 (eps + max|v|)
    ≥ 8u (eps + max|v|) keeps every such q inside the window despite the rounding of the sum.
    """
    return eps + SLACK * (eps + max(abs(float(ordered[0])), abs(float(ordered[-1]))))


def expand_ranges(
    lo: IntArray, hi: IntArray, owner: IntArray
) -> tuple[IntArray, IntArray, IntArray]:
    """All (owner[k], m) for m in [lo[k], hi[k]) — ragged ranges flattened with numpy.

    Returns the two flat arrays and where each range starts in them (``lo`` may not be
    empty).
    """
    length = hi - lo
    ends = length.cumsum()
    starts = ends - length
    first = owner.repeat(length)
    second = np.arange(int(ends[-1]), dtype=np.int64) + (lo - starts).repeat(length)
    return first, second, starts
