"""One scene's tracks against its ground truth, counted by ``motmetrics``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lcfusion.core.tracking_metrics import TrackingCounts
from lcfusion.core.types import FloatArray
from lcfusion.errors import EvaluationError

__all__ = ["MOT_INSTALL_HINT", "MotAccumulator"]

MOT_INSTALL_HINT = "pip install 'lcfusion[eval]' (motmetrics)"

#: The motmetrics figures a scene's counts are read from.
_METRICS = [
    "num_frames",
    "num_objects",
    "num_detections",
    "num_misses",
    "num_false_positives",
    "num_switches",
    "motp",
    "idtp",
    "idfp",
    "idfn",
]


def _motmetrics() -> Any:
    try:
        import motmetrics
    except ImportError as err:
        msg = f"tracking metrics need motmetrics: {MOT_INSTALL_HINT}"
        raise EvaluationError(msg) from err
    return motmetrics


class MotAccumulator:
    """A ``motmetrics.MOTAccumulator`` over one scene's frames.

    Distances are plain metres (not squared), so motmetrics' MOTP is the mean matched
    distance, metres. Object ids are numbered in order of appearance (motmetrics keeps ids
    as numbers).

    Raises:
        EvaluationError: motmetrics is not installed.
    """

    def __init__(self) -> None:
        self._mm = _motmetrics()
        self._acc = self._mm.MOTAccumulator(auto_id=True)
        self._frames = 0
        self._numbers: dict[str, int] = {}

    def update(
        self, object_ids: Sequence[str], track_ids: Sequence[int], distances: FloatArray, /
    ) -> None:
        """One frame: object and track ids, and their (M, N) distances (NaN: no match)."""
        matrix = np.asarray(distances, dtype=np.float64).reshape(len(object_ids), len(track_ids))
        numbers = [self._numbers.setdefault(o, len(self._numbers)) for o in object_ids]
        self._acc.update(numbers, list(track_ids), matrix)
        self._frames += 1

    def counts(self) -> TrackingCounts:
        """The scene's CLEAR-MOT and identity counts."""
        if self._frames == 0:
            return TrackingCounts()
        summary = self._mm.metrics.create().compute(self._acc, metrics=_METRICS, name="scene")
        row = summary.loc["scene"]

        def count(name: str) -> int:
            return int(row[name])

        matches = count("num_detections")  # every matched pair, the switches among them
        motp = float(row["motp"])
        return TrackingCounts(
            frames=count("num_frames"),
            objects=count("num_objects"),
            matches=matches,
            misses=count("num_misses"),
            false_positives=count("num_false_positives"),
            switches=count("num_switches"),
            distance_sum_m=motp * matches if matches and np.isfinite(motp) else 0.0,
            idtp=count("idtp"),
            idfp=count("idfp"),
            idfn=count("idfn"),
        )
