"""Open-set answers: ``unknown`` when a classifier's top-1 probability is below a threshold.

The rule is the maximum-softmax-probability test, written as one more class: ``unknown``
scores the threshold ``t`` itself, beside the model's C probabilities, and the top-k is taken
over the C + 1 scores. So ``unknown`` comes first exactly when every class scores below
``t``, and summing scores over a cluster's boxes (cumulative voting) weighs a rejection like
any other answer of the same strength.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from lcfusion.core.preprocessing import top_k_predictions
from lcfusion.core.types import Prediction
from lcfusion.errors import ClassifierError

__all__ = [
    "DEFAULT_REJECT_FRACTION",
    "MAX_THRESHOLD",
    "UNKNOWN_LABEL",
    "choose_unknown_threshold",
    "open_set_predictions",
]

#: The label of an open-set rejection.
UNKNOWN_LABEL = "unknown"
#: Fraction of the correctly classified validation crops the chosen threshold may reject.
DEFAULT_REJECT_FRACTION = 0.02
#: Highest threshold chosen: a softmax that saturates at 1.0 still leaves room above it.
MAX_THRESHOLD = 0.99


def open_set_predictions(
    probabilities: NDArray[np.floating], labels: Sequence[str], k: int, threshold: float
) -> list[Prediction]:
    """Top-k over the C class probabilities and ``unknown`` scoring ``threshold``.

    Args:
        probabilities: (N, C) class probabilities.
        labels: the C class names.
        k: how many (label, score) pairs per crop, ``unknown`` included when it ranks.
        threshold: in (0, 1); a class scoring exactly ``threshold`` still ranks above
            ``unknown`` (ties keep the lower index, and ``unknown`` comes last).
    """
    if not 0.0 < threshold < 1.0:
        raise ClassifierError(f"the unknown threshold must be in (0, 1), got {threshold}")
    probs = np.asarray(probabilities, dtype=np.float64)
    if probs.ndim != 2:
        raise ClassifierError(f"expected (N, C) probabilities, got shape {probs.shape}")
    scores = np.concatenate([probs, np.full((probs.shape[0], 1), threshold)], axis=1)
    return top_k_predictions(scores, [*labels, UNKNOWN_LABEL], k)


def choose_unknown_threshold(
    top1_probabilities: NDArray[np.floating],
    correct: NDArray[np.bool_],
    n_classes: int,
    reject_fraction: float = DEFAULT_REJECT_FRACTION,
) -> float:
    """The open-set threshold chosen on a validation split.

    The highest threshold that rejects at most ``reject_fraction`` of the correctly
    classified validation crops: the ``reject_fraction`` quantile of their top-1
    probabilities (an observed value, so for fewer than ``1 / reject_fraction`` crops the
    smallest one, which is kept). Clipped to [1 / ``n_classes``, :data:`MAX_THRESHOLD`]:
    never below chance, and below a saturated softmax. Without a correct crop, chance.

    Args:
        top1_probabilities: (N,) each validation crop's top-1 probability.
        correct: (N,) whether its top-1 label was the true one.
        n_classes: the model's number of classes (≥ 2).
        reject_fraction: in [0, 1).
    """
    if n_classes < 2:
        raise ClassifierError(f"an open-set threshold needs >= 2 classes, got {n_classes}")
    if not 0.0 <= reject_fraction < 1.0:
        raise ClassifierError(f"reject_fraction must be in [0, 1), got {reject_fraction}")
    top1 = np.asarray(top1_probabilities, dtype=np.float64)
    right = np.asarray(correct, dtype=bool)
    if top1.shape != right.shape or top1.ndim != 1:
        raise ClassifierError(
            f"top-1 probabilities {top1.shape} and correctness {right.shape} must be (N,)"
        )
    chance = 1.0 / n_classes
    kept = top1[right]
    if kept.size == 0:
        return chance
    quantile = float(np.quantile(kept, reject_fraction, method="lower"))
    return float(min(max(quantile, chance), MAX_THRESHOLD))
