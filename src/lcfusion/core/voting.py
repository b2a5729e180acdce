"""Voting: pick one label and one box from the classifier's top-k over a cluster's boxes.

* **cumulative** (the thesis' scheme): every label's probabilities are summed over the boxes
  in whose top-k it appears; the label with the highest sum wins, and the chosen box is the
  one that gave that label its highest probability. Ties: the label with the higher single
  best probability, then the one whose best box comes first, then the alphabetically first
  label; between boxes with equal probability the earliest box wins.
* **simple**: the highest top-1 probability over the boxes wins, label and box together.
  Ties: the earliest box wins.

Probabilities may be in [0, 1] or in percent (as in the thesis' tables): the schemes only
add and compare them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from lcfusion.core.types import Prediction
from lcfusion.errors import VotingError

__all__ = ["Vote", "VotingScheme", "cumulative_scores", "vote"]


class VotingScheme(str, Enum):
    """The two voting schemes of the method."""

    CUMULATIVE = "cumulative"
    SIMPLE = "simple"


@dataclass(frozen=True)
class Vote:
    """The outcome of voting over one cluster's boxes.

    Attributes:
        label: the winning label.
        score: the label's cumulative sum (cumulative) or its top-1 probability (simple).
        box_index: index (into the predictions) of the chosen box.
        probability: the chosen box's probability for ``label``.
    """

    label: str
    score: float
    box_index: int
    probability: float


def _check(predictions: Sequence[Prediction]) -> None:
    if not predictions:
        raise VotingError("voting needs at least one box prediction, got none")
    for index, prediction in enumerate(predictions):
        if not prediction.top_k:
            raise VotingError(f"box {index} has an empty top-k")
        for label, probability in prediction.top_k:
            if not math.isfinite(probability) or probability < 0.0:
                raise VotingError(
                    f"box {index}: probability of '{label}' must be finite and >= 0, "
                    f"got {probability}"
                )


def cumulative_scores(predictions: Sequence[Prediction]) -> dict[str, float]:
    """Per label, the sum of its probabilities over the boxes' top-k lists (thesis Table 3.6)."""
    _check(predictions)
    scores: dict[str, float] = {}
    for prediction in predictions:
        for label, probability in prediction.top_k:
            scores[label] = scores.get(label, 0.0) + probability
    return scores


def _best_box(predictions: Sequence[Prediction], label: str) -> tuple[int, float]:
    best_index, best_probability = -1, -1.0
    for index, prediction in enumerate(predictions):
        for candidate, probability in prediction.top_k:
            if candidate == label and probability > best_probability:
                best_index, best_probability = index, probability
    return best_index, best_probability


def vote(
    predictions: Sequence[Prediction], scheme: VotingScheme | str = VotingScheme.CUMULATIVE
) -> Vote:
    """Vote over the boxes' predictions (one :class:`Prediction` per box, in box order).

    Raises:
        VotingError: no predictions, an empty top-k, a negative or non-finite probability, or
            an unknown scheme.
    """
    try:
        scheme = VotingScheme(scheme)
    except ValueError as err:
        raise VotingError(
            f"unknown voting scheme '{scheme}', expected cumulative or simple"
        ) from err
    if scheme is VotingScheme.SIMPLE:
        _check(predictions)
        best = max(
            range(len(predictions)),
            key=lambda i: (predictions[i].top1[1], -i),
        )
        label, probability = predictions[best].top1
        return Vote(label, probability, best, probability)
    scores = cumulative_scores(predictions)
    ranked = []
    for label, score in scores.items():
        box_index, probability = _best_box(predictions, label)
        ranked.append((-score, -probability, box_index, label))
    ranked.sort()
    neg_score, neg_probability, box_index, label = ranked[0]
    return Vote(label, -neg_score, box_index, -neg_probability)
