"""Hypothesis strategies of 2-D DBSCAN feature sets shared by the exactness tests."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

__all__ = ["GRID_POINTS", "REAL_POINTS"]

#: Dyadic grid coordinates (multiples of 1/8): exact ties at eps and exact duplicates are
#: common, and every distance is computed without rounding by every implementation.
GRID_POINTS = arrays(
    np.float64,
    st.tuples(st.integers(0, 150), st.just(2)),
    elements=st.integers(-24, 24).map(lambda k: k / 8.0),
)
#: Random floats in [−3, 3]², up to 150 points.
REAL_POINTS = arrays(
    np.float64,
    st.tuples(st.integers(0, 150), st.just(2)),
    elements=st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False),
)
