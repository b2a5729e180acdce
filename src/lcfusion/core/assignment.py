"""One-to-one matching within a distance: the assignment every evaluation shares.

:func:`match_within` pairs rows with columns of a distance matrix (detections with objects,
cluster centroids with labelled positions) so that no row or column is used twice, the
number of pairs within ``limit`` is as large as possible, and among such matchings the summed
distance is smallest (scipy's ``linear_sum_assignment`` on gated costs).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from lcfusion.core.types import FloatArray

__all__ = ["match_within"]


def match_within(distance: FloatArray, limit: float) -> list[tuple[int, int]]:
    """(row, column) pairs of an optimal one-to-one matching within ``limit``, by row.

    ``distance`` is (N, M), non-negative and finite; a pair counts when its distance is at
    most ``limit``. Empty when either side is empty.
    """
    n_rows, n_cols = distance.shape
    if n_rows == 0 or n_cols == 0:
        return []
    within = distance <= limit
    # A pair beyond the limit costs more than every pair within it together, so the
    # assignment first maximises the pairs within the limit, then shortens them.
    out_of_reach = 2.0 * limit * (min(n_rows, n_cols) + 1)
    rows, cols = linear_sum_assignment(np.where(within, distance, out_of_reach))
    return sorted((int(r), int(c)) for r, c in zip(rows, cols, strict=True) if within[r, c])
