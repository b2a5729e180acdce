"""Open-set answers: ``unknown`` when a classifier's top-1 probability is below a threshold.

The rule is the maximum-softmax-probability test, written as one more class: ``unknown``
scores the threshold ``t`` itself, beside the model's C probabilities, and the top-k is taken
over the C + 1 scores. So ``unknown`` comes first exactly when every class scores below
``t``, and summing scores over a cluster's boxes (cumulative voting) weighs a rejection like
any other answer of the same strength.

Beside the 1000 ImageNet classes (``--keep-imagenet``) the new classes need another guard:
a linear head trained on a few crops of a printed marker also scores high on keyboards and
monitors. There the new outputs are *gated*: each class has a prototype (the mean direction
of its training features), and a crop whose features are less similar (cosine) to every
prototype than a gate chosen on the validation crops and on negative photos gets no new
class (:func:`choose_novelty_gate`).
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
    "UNKNOWN_LABEL",
    "choose_novelty_gate",
    "choose_unknown_threshold",
    "class_prototypes",
    "open_set_predictions",
    "prototype_similarity",
]

#: The label of an open-set rejection.
UNKNOWN_LABEL = "unknown"
#: Fraction of the correctly classified validation crops the chosen threshold may reject.
DEFAULT_REJECT_FRACTION = 0.02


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

    Halfway between chance (1 / ``n_classes``) and q, the ``reject_fraction`` quantile of
    the correctly classified validation crops' top-1 probabilities (an observed value, so for
    fewer than ``1 / reject_fraction`` crops the smallest one). q alone is the highest
    threshold that keeps all but that fraction of them; a validation split of a few crops
    per class overestimates how sure the model is of views it has not seen (held-out marker
    views fell below the smallest validation probability), hence the margin. It stays
    below 1 even for a saturated softmax; without a correct crop, it is chance.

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
    return (max(quantile, chance) + chance) / 2.0


def class_prototypes(
    features: NDArray[np.floating], labels: NDArray[np.integer], n_classes: int
) -> NDArray[np.float32]:
    """(K, D) unit-length mean direction of each class's (N, D) features.

    Preconditions: every class in ``range(n_classes)`` has at least one row.
    """
    unit = _unit_rows(np.asarray(features, dtype=np.float64))
    means = np.stack([unit[np.asarray(labels) == k].mean(axis=0) for k in range(n_classes)])
    return _unit_rows(means).astype(np.float32)


def prototype_similarity(
    features: NDArray[np.floating], prototypes: NDArray[np.floating]
) -> NDArray[np.float64]:
    """(N,) each feature row's largest cosine similarity to any prototype."""
    unit = _unit_rows(np.asarray(features, dtype=np.float64))
    similarity: NDArray[np.float64] = (unit @ np.asarray(prototypes, np.float64).T).max(axis=1)
    return similarity


def choose_novelty_gate(
    validation_similarity: NDArray[np.floating],
    negative_similarity: NDArray[np.floating],
    reject_fraction: float = DEFAULT_REJECT_FRACTION,
) -> float:
    """The prototype similarity below which a crop is none of the new classes.

    Halfway between the most similar negative (a photo of something else) and the
    ``reject_fraction`` quantile of the validation crops' similarities; when the two
    overlap, that quantile itself (the validation crops keep their recall).
    """
    low = float(np.quantile(np.asarray(validation_similarity), reject_fraction, method="lower"))
    high_negative = float(np.max(negative_similarity)) if len(negative_similarity) else -1.0
    if high_negative >= low:
        return low
    return (low + high_negative) / 2.0


def _unit_rows(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    norms = np.linalg.norm(rows, axis=1, keepdims=True)
    unit: NDArray[np.float64] = rows / np.maximum(norms, 1e-12)
    return unit
