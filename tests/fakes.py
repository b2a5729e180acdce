"""Fakes that implement lcfusion's ports, for app-layer tests without torch, ROS or MuJoCo.

Import them as ``from tests.fakes import FakeClassifier``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from lcfusion.core.frames import FrameRecord
from lcfusion.core.types import BoxProposal, Cluster, Detection, Prediction, UInt8Image

__all__ = ["BLUE", "RED", "FakeClassifier", "RecordingSink", "by_colour", "detection_at"]

#: 60×60 RGB crops of one colour: what :func:`by_colour` tells apart.
RED = np.zeros((60, 60, 3), np.uint8)
RED[..., 0] = 220
BLUE = np.zeros((60, 60, 3), np.uint8)
BLUE[..., 2] = 220


def by_colour(crop: UInt8Image) -> Prediction:
    """'red poster' or 'blue poster', whichever colour dominates the crop."""
    red, blue = float(crop[..., 0].mean()), float(crop[..., 2].mean())
    top = ("red poster", "blue poster") if red > blue else ("blue poster", "red poster")
    return Prediction(((top[0], 0.8), (top[1], 0.1)))


class FakeClassifier:
    """A scripted :class:`lcfusion.core.ports.Classifier` that records every call.

    Args:
        responses: either a function ``crop -> Prediction`` called for every crop, or a
            sequence of predictions handed out in order, one per crop, across all calls
            (running out raises ``AssertionError`` naming how many crops were asked for).
        labels: the label set reported by :attr:`labels`; by default the labels that appear
            in ``responses`` (in order of first appearance) when it is a sequence, else ``()``.
        name: the model name reported by :attr:`name`.

    Attributes:
        calls: one entry per :meth:`classify` invocation, holding the crops it received
            (``len(fake.calls)`` is the number of forward passes).
        top_ks: the ``top_k`` argument of each invocation.
    """

    def __init__(
        self,
        responses: Callable[[UInt8Image], Prediction] | Sequence[Prediction],
        labels: Sequence[str] | None = None,
        name: str = "fake",
    ) -> None:
        self._responses = responses
        self._next = 0
        self._name = name
        if labels is None:
            seen: dict[str, None] = {}
            if not callable(responses):
                for prediction in responses:
                    for label, _ in prediction.top_k:
                        seen.setdefault(label, None)
            labels = tuple(seen)
        self._labels = tuple(labels)
        self.calls: list[tuple[UInt8Image, ...]] = []
        self.top_ks: list[int] = []

    @property
    def name(self) -> str:
        """The model name given at construction."""
        return self._name

    @property
    def labels(self) -> Sequence[str]:
        """The label set given at construction (or collected from the scripted responses)."""
        return self._labels

    @property
    def n_crops(self) -> int:
        """Total number of crops classified so far, over all calls."""
        return sum(len(crops) for crops in self.calls)

    def classify(self, crops: Sequence[UInt8Image], top_k: int = 5) -> list[Prediction]:
        """Record the call and return one scripted prediction per crop, cut to ``top_k``."""
        self.calls.append(tuple(crops))
        self.top_ks.append(top_k)
        predictions: list[Prediction] = []
        for crop in crops:
            if callable(self._responses):
                prediction = self._responses(crop)
            else:
                if self._next >= len(self._responses):
                    raise AssertionError(
                        f"FakeClassifier scripted {len(self._responses)} predictions, "
                        f"but crop number {self._next + 1} was asked for"
                    )
                prediction = self._responses[self._next]
                self._next += 1
            predictions.append(Prediction(prediction.top_k[:top_k]))
        return predictions


def detection_at(
    label: str, score: float, distance_m: float, bearing_rad: float = 0.0
) -> Detection:
    """A detection of ``label`` on a one-point cluster at ``distance_m`` along ``bearing_rad``."""
    point = np.array(
        [[distance_m * math.cos(bearing_rad), distance_m * math.sin(bearing_rad), 0.0]]
    )
    cluster = Cluster(
        label=0,
        points_laser_m=point,
        points_camera_m=point,
        beam_index=np.zeros(1, dtype=np.int64),
        centroid_laser_m=point[0],
        nearest_m=distance_m,
        bearing_min_rad=bearing_rad,
        bearing_max_rad=bearing_rad,
        width_m=0.0,
    )
    box = BoxProposal(0, 0, 0, 0)
    return Detection(label, score, box, (box,), distance_m, bearing_rad, cluster, "fake", score)


class RecordingSink:
    """A :class:`~lcfusion.core.ports.DetectionSink` keeping every record in a list."""

    def __init__(self) -> None:
        self.records: list[FrameRecord] = []
        self.closed = False

    def write(self, record: FrameRecord) -> None:
        """Keep ``record``."""
        self.records.append(record)

    def close(self) -> None:
        """Note that the sink was closed."""
        self.closed = True
