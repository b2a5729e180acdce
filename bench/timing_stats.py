"""Summary statistics the benchmark scripts share (plain Python, numpy only)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def summary(samples_ms: Sequence[float]) -> dict[str, float]:
    """Median, p90, p99 and count of a list of milliseconds."""
    values = np.asarray(samples_ms, dtype=np.float64)
    return {
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "p99": float(np.percentile(values, 99)),
        "n": int(values.size),
    }
